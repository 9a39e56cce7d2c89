"""The device-side data contract: the constants struct, the packed particle records and the equation of state.

Device functions and structs only (no kernels, so no compiled module of its own). Names follow the host:
x position [m], v velocity [m/s], rho density [kg/m^3], p pressure [Pa], h smoothing length [m],
dp particle spacing [m], W the smoothing kernel.

Records: every step the particles are sorted by cell and packed into two 16-byte records that the neighbour
loop reads, ``x_rho`` = (x, +-rho) and ``v_p`` = (v, p / rho^2); the density's sign marks the kind
(negative: boundary particle), so a pass needs no id load to tell fluid from wall.
"""

import warp as wp
from warp_sph.kernels.smoothing import KernelParams

# Tait exponent for water (Batchelor 1967; Monaghan 1994). The one definition: the host reads it from here.
# tait_pressure and sound_speed expand s^GAMMA and s^((GAMMA - 1) / 2) as products, so they assume 7.
GAMMA = 7.0

DIFFUSION_NONE = 0
DIFFUSION_MOLTENI = 1
DIFFUSION_FOURTAKAS = 2

WALL_DYNAMIC = 0
WALL_ADAMI = 1
WALL_MDBC = 2

VISCOSITY_ARTIFICIAL = 0
VISCOSITY_LAMINAR = 1

# Scene names of the compile-time scheme options above.
DIFFUSION = {"none": DIFFUSION_NONE, "molteni": DIFFUSION_MOLTENI, "fourtakas": DIFFUSION_FOURTAKAS}
WALL = {"dynamic": WALL_DYNAMIC, "adami": WALL_ADAMI, "mdbc": WALL_MDBC}
VISCOSITY = {"artificial": VISCOSITY_ARTIFICIAL, "laminar": VISCOSITY_LAMINAR}


@wp.struct
class SphConstants:
    """Everything the SPH kernels need that stays constant over a run; built once by
    :func:`warp_sph.model.sph_constants`.

    Attributes:
        kernel: The smoothing kernel (its own ``h`` is the smoothing length).
        n_fluid: Number of fluid particles (those with ids below it).
        mass: Particle mass [kg] (the same for every particle).
        rho0: Reference density [kg/m^3].
        b_tait: Tait stiffness B = rho0 c0^2 / GAMMA [Pa].
        c0: Reference speed of sound [m/s].
        half_support: Length scale of viscosity, diffusion and time step: support radius / 2 [m] (the
            smoothing length of the 2h-support kernels; the same meaning for every kernel).
        eta2: Regularisation of 1/r^2: 0.01 half_support^2 [m^2].
        eta2_laminar: Regularisation of 1/r^2 in the laminar viscosity: 0.01 dp^2 [m^2].
        delta: delta-SPH diffusion coefficient [-].
        alpha: Artificial viscosity coefficient [-].
        nu: Kinematic viscosity [m^2/s] (laminar model).
        gravity: Gravity [m/s^2] (also sets the hydrostatic part of the delta-SPH diffusion).
        body_force: Any other constant acceleration [m/s^2] (e.g. the driving force of Poiseuille flow).
        domain_min: Lower corner of the box the fluid must stay in [m].
        domain_max: Upper corner of that box [m].
        period: Domain length along periodic axes, 0 along the others [m].
        background_pressure: Uniform pressure added in the momentum equation only [Pa].
        shift: Particle shifting coefficient A [-]; 0 disables shifting.
        w_dp: W(dp), the kernel at the initial particle spacing [1/m^d] (set when shifting).
        dimensions: Number of space dimensions d.
        own_axis: Axis along which this rank's particles are cut from the others' (domain decomposition).
        own_min: Lower end of this rank's slab along ``own_axis`` [m] (-1e30 for one rank).
        own_max: Upper end (exclusive) [m] (1e30 for one rank): only particles in the slab set the time step
            and count in the checks, so that halo copies of other ranks' particles neither repeat nor
            distort them.
    """

    kernel: KernelParams
    n_fluid: int
    mass: float
    rho0: float
    b_tait: float
    c0: float
    half_support: float
    eta2: float
    eta2_laminar: float
    delta: float
    alpha: float
    nu: float
    gravity: wp.vec3
    body_force: wp.vec3
    domain_min: wp.vec3
    domain_max: wp.vec3
    period: wp.vec3
    background_pressure: float
    shift: float
    w_dp: float
    dimensions: int
    own_axis: int
    own_min: float
    own_max: float


@wp.struct
class Records:
    """Cell-ordered particles packed for the neighbour loop.

    Attributes:
        x_rho: (n,) vec4: position x [m] and density rho [kg/m^3], negative for boundary particles.
        v_p: (n,) vec4: velocity v [m/s] and p / rho^2 [m^5/(kg s^2)] (p including the background pressure).
    """

    x_rho: wp.array[wp.vec4]
    v_p: wp.array[wp.vec4]


@wp.func
def owns(consts: SphConstants, x: wp.vec3):
    """Whether a particle at ``x`` belongs to this rank's slab (always, for one rank)."""
    return x[consts.own_axis] >= consts.own_min and x[consts.own_axis] < consts.own_max


@wp.func
def xyz(a: wp.vec4):
    """The first three components of a record."""
    return wp.vec3(a[0], a[1], a[2])


@wp.func
def tait_pressure(consts: SphConstants, rho: float):
    """Tait equation of state p = B ((rho / rho0)^GAMMA - 1) [Pa], GAMMA = 7 expanded as products."""
    s = rho / consts.rho0
    s2 = s * s
    return consts.b_tait * (s2 * s2 * s2 * s - 1.0)


@wp.func
def tait_density(consts: SphConstants, p: float):
    """The Tait equation inverted: rho = rho0 (p / B + 1)^(1 / GAMMA) [kg/m^3]."""
    return consts.rho0 * wp.pow(p / consts.b_tait + 1.0, 1.0 / wp.static(GAMMA))


@wp.func
def sound_speed(consts: SphConstants, rho: float):
    """Local speed of sound c0 (rho / rho0)^((GAMMA - 1) / 2) = c0 (rho / rho0)^3 [m/s]."""
    s = rho / consts.rho0
    return consts.c0 * s * s * s


@wp.func
def pack_records(consts: SphConstants, x: wp.vec3, v: wp.vec3, rho: float, fluid: bool):
    """The two records of one particle: (x, +-rho) and (v, p / rho^2)."""
    w = rho
    if not fluid:
        w = -rho
    # The momentum equation sees p + p_background: a uniform pressure changes no physics but keeps the
    # particle arrangement regular where p would otherwise go negative (tensile instability).
    p_total = tait_pressure(consts, rho) + consts.background_pressure
    return wp.vec4(x[0], x[1], x[2], w), wp.vec4(v[0], v[1], v[2], p_total / (rho * rho))


@wp.func
def wrap_position(consts: SphConstants, x: wp.vec3):
    """x moved into [domain_min, domain_min + period) along periodic axes."""
    out = x
    for a in range(3):
        if consts.period[a] > 0.0:
            out[a] = x[a] - consts.period[a] * wp.floor((x[a] - consts.domain_min[a]) / consts.period[a])
    return out
