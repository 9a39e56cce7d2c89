"""Weakly-compressible SPH: the rates and summation-density passes, time integration and run-time checks.

Particles carry their original index in ``ids``: ids [0, n_fluid) are fluid, [n_fluid, n) boundary particles.
The passes over neighbours are :class:`~warp_sph.kernels.neighbours.NeighbourPass` es run by the one
neighbour loop of :mod:`warp_sph.kernels.neighbours`; the scheme switches (density diffusion, viscosity,
wall model) are compile-time options of :func:`rates_pass`, so the pair loop carries no branch on them.
Boundary particles move only as their wall's prescribed motion moves them (``warp_sph.motion``); their records
hold the wall's velocity. With WALL_DYNAMIC they are dynamic boundary particles (Crespo et al. 2007,
as in DualSPHysics): their density evolves by the continuity equation from fluid neighbours and they exert
pressure through the Tait equation. With WALL_ADAMI ``kernels.corrections.WALLS`` sets their pressure and a
fictitious no-slip velocity (a separate array) from the fluid before every rates pass (Adami et al. 2012); with
WALL_MDBC ``kernels.corrections.MDBC`` sets their density from the fluid at a ghost node mirrored through the wall
face, and a fictitious velocity, before every rates pass (English et al. 2022), and walls get no rates of their own.
The continuity equation always sees the wall's own velocity; laminar viscosity sees the fictitious velocity of
Adami and mDBC walls, artificial viscosity that of mDBC walls.

Equations (r_ij = x_i - x_j, v_ij = v_i - v_j, grad_i W_ij = r_ij / r W'(r), V_j = m_j / rho_j):
    Tait EOS           p = B ((rho / rho0)^7 - 1),  B = rho0 c0^2 / 7,  c = c0 (rho / rho0)^3
    continuity         drho_i/dt = sum_j m_j v_ij . grad_i W_ij + D_i
    delta-SPH          D_i = 2 delta h c0 sum_j (rho_j - rho_i - rho^H_ji) (-r W') / (r^2 + eta^2) V_j
                       (Molteni & Colagrossi 2009; rho^H_ji = 0 for ``molteni``, the hydrostatic part
                       rho0 ((1 + rho0 g.(x_j - x_i) / B)^(1/7) - 1) ~ rho0 g.(x_j - x_i) / c0^2 for
                       ``fourtakas``, Fourtakas et al. 2019)
    momentum           dv_i/dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) grad_i W_ij + g + f_laminar
    artificial visc.   Pi_ij = -alpha c_ij mu_ij / rho_ij if v_ij . r_ij < 0, mu_ij = h v_ij . r_ij / (r^2 + eta^2)
                       (Monaghan 1992; c_ij, rho_ij pair means)
    laminar visc.      f_i = sum_j m_j nu (rho_i + rho_j) / (rho_i rho_j) r W' / (r^2 + eta_l^2) v_ij  (Morris 1997,
                       eta_l^2 = 0.01 dp^2)
    time step          dt = min(CFL min_i(sqrt(h / |a_i|), h / (c_i + max_j |mu_ij|)), 0.125 h^2 / nu [laminar])
                       (Monaghan & Kos 1999, as in DualSPHysics)
Here h is ``consts.half_support`` (the kernel's support radius / 2: the smoothing length of the 2h-support
kernels), so the viscosity, diffusion and time-step constants mean the same for every kernel;
eta^2 = 0.01 h^2.
"""

import functools

import warp as wp
from warp_sph.kernels.constants import (
    DIFFUSION_FOURTAKAS,
    DIFFUSION_NONE,
    VISCOSITY_ARTIFICIAL,
    VISCOSITY_LAMINAR,
    WALL_ADAMI,
    WALL_MDBC,
    Records,
    SphConstants,
    owns,
    pack_records,
    sound_speed,
    wrap_position,
    xyz,
)
from warp_sph.kernels.neighbours import NeighbourPass
from warp_sph.kernels.smoothing import kernel_dwdr, kernel_dwdr_fixed, kernel_w

wp.set_module_options({"enable_backward": False})

# Indices into the check counters written by :func:`check_fluid`.
CHECK_NONFINITE = wp.constant(0)
CHECK_OUTSIDE = wp.constant(1)
CHECK_COMPRESSED = wp.constant(2)
# A fluid particle counts as compressed (``check_fluid``) where rho / rho0 - 1 exceeds this.
COMPRESSION_LIMIT = wp.constant(0.03)


# --- rates: continuity, momentum and the stable time step, one fused pass ------------------------------


@wp.struct
class RatesInputs:
    """Attributes: wall_velocity: (n,) fictitious no-slip velocity of Adami wall particles [m/s] (read only
    with Adami walls and laminar viscosity; one unused entry otherwise). needed_min, needed_max: the particles
    whose rates are computed, by their coordinate along ``consts.own_axis`` [m]; the others get no pair terms
    (a rank's halo copies whose rates no owned particle's step depends on; +-1e30 for one rank)."""

    wall_velocity: wp.array[wp.vec3]
    needed_min: float
    needed_max: float


@wp.struct
class RatesOutputs:
    """Attributes: dvdt: (n,) acceleration [m/s^2]; drhodt: (n,) density rate [kg/(m^3 s)]; dt: (1,) running
    min over fluid particles of the stable step without the CFL factor [s] (must hold a large value before
    the launch)."""

    dvdt: wp.array[wp.vec3]
    drhodt: wp.array[float]
    dt: wp.array[float]


@wp.struct
class RatesParticle:
    x: wp.vec3
    active: bool
    v: wp.vec3
    fluid: bool
    rho: float
    p_r2: float
    c: float
    acc: wp.vec3
    drho: float
    mu_max: float


@wp.func
def monaghan_pi(consts: SphConstants, c_i: float, rho_i: float, rho_j: float, mu: float):
    """-Pi_ij of an approaching pair (v_ij . r_ij < 0): alpha c_ij mu_ij / rho_ij, pair means [m^5/(kg s^2)]
    (the rates pass and the wall-force pass share it, so the two see the same pair force)."""
    c_ij = 0.5 * (c_i + sound_speed(consts, rho_j))
    return consts.alpha * c_ij * mu / (0.5 * (rho_i + rho_j))


@wp.func
def laminar_factor(consts: SphConstants, rho_i: float, rho_j: float, r: float, r2: float, dw: float):
    """m nu (rho_i + rho_j) / (rho_i rho_j) r W' / (r^2 + eta_l^2): the laminar term is this times v_ij [1/s]."""
    return consts.mass * consts.nu * (rho_i + rho_j) / (rho_i * rho_j) * r * dw / (r2 + consts.eta2_laminar)


@functools.cache
def rates_pass(diffusion: int, viscosity: int, wall: int, shape: int | None = None) -> NeighbourPass:
    """The rates pass with the scheme options fixed at compile time (``constants.DIFFUSION_*``,
    ``VISCOSITY_*``, ``WALL_*``, and the kernel's shape id of ``smoothing``, or None to read it at run time).
    Records must be packed by ``pack_records``; ``reach[0]`` is how far they moved since they were binned."""
    fixed_shape = shape is not None
    shape_id = shape if fixed_shape else 0
    diffusive = diffusion != DIFFUSION_NONE
    fourtakas = diffusion == DIFFUSION_FOURTAKAS
    artificial = viscosity == VISCOSITY_ARTIFICIAL
    laminar = viscosity == VISCOSITY_LAMINAR
    adami_laminar = laminar and wall == WALL_ADAMI
    mdbc = wall == WALL_MDBC
    # The walls' fictitious velocity (``inputs.wall_velocity``) enters the viscous terms: Adami walls' in the
    # laminar term, mDBC walls' in either viscosity.
    fictitious = adami_laminar or mdbc

    @wp.func
    def begin(i: int, consts: SphConstants, rec: Records, inputs: RatesInputs):
        ai = rec.x_rho[i]
        bi = rec.v_p[i]
        q = RatesParticle()
        q.x = xyz(ai)
        q.active = q.x[consts.own_axis] >= inputs.needed_min and q.x[consts.own_axis] < inputs.needed_max
        q.v = xyz(bi)
        q.fluid = ai[3] > 0.0
        if wp.static(mdbc):
            q.active = q.active and q.fluid  # mDBC sets wall densities from the fluid: walls need no rates
        q.rho = wp.abs(ai[3])
        q.p_r2 = bi[3]
        q.c = sound_speed(consts, q.rho)
        q.acc = wp.vec3(0.0)
        q.drho = 0.0
        q.mu_max = 0.0
        return q

    @wp.func
    def pair(
        q: RatesParticle,
        j: int,
        aj: wp.vec4,
        rij: wp.vec3,
        r2: float,
        consts: SphConstants,
        rec: Records,
        inputs: RatesInputs,
        outputs: RatesOutputs,
    ):
        out = q
        fluid_j = aj[3] > 0.0
        # Boundary particles interact with fluid only; a particle does not interact with itself.
        if r2 == 0.0 or not (q.fluid or fluid_j):
            return out
        bj = rec.v_p[j]
        rhoi = q.rho
        rhoj = wp.abs(aj[3])
        r = wp.sqrt(r2)
        if wp.static(fixed_shape):
            dw = kernel_dwdr_fixed(consts.kernel, r, wp.static(shape_id))  # r2 < support^2: inside the support
        else:
            dw = kernel_dwdr(consts.kernel, r)
        grad = rij * (dw / r)
        # Wall records hold the wall's own velocity (zero at rest).
        vij = q.v - xyz(bj)
        out.drho += consts.mass * wp.dot(vij, grad)
        if q.fluid:
            vol_j = consts.mass / rhoj
            if wp.static(diffusive):
                if fluid_j:
                    drho_ji = rhoj - rhoi
                    if wp.static(fourtakas):
                        # rho0 ((1 + rho0 g.(x_j - x_i) / B)^(1/7) - 1) to first order: the argument's excess is
                        # 7 g dz / c0^2 < 1e-2 over a kernel support, so the error is < 1e-5 of the term.
                        drho_ji -= consts.rho0 / (consts.c0 * consts.c0) * wp.dot(consts.gravity, -rij)
                    diffusion_scale = 2.0 * consts.delta * consts.half_support * consts.c0
                    out.drho += diffusion_scale * drho_ji * (-r * dw) / (r2 + consts.eta2) * vol_j
            vij_visc = vij
            if wp.static(fictitious):
                if not fluid_j:
                    # The wall's fictitious velocity, for viscosity only.
                    vij_visc = q.v - inputs.wall_velocity[j]
            vr = wp.dot(vij_visc, rij)
            mu = consts.half_support * vr / (r2 + consts.eta2)
            out.mu_max = wp.max(q.mu_max, wp.abs(mu))
            pij = q.p_r2 + bj[3]
            if wp.static(artificial):
                if vr < 0.0:
                    pij -= monaghan_pi(consts, q.c, rhoi, rhoj, mu)
            out.acc -= (consts.mass * pij) * grad
            if wp.static(laminar):
                out.acc += laminar_factor(consts, rhoi, rhoj, r, r2, dw) * vij_visc
        return out

    @wp.func
    def finish(
        i: int, q: RatesParticle, consts: SphConstants, rec: Records, inputs: RatesInputs, outputs: RatesOutputs
    ):
        acc = q.acc
        if q.fluid:
            acc += consts.gravity + consts.body_force
        if q.fluid and owns(consts, q.x):
            dt_force = wp.sqrt(consts.half_support / wp.max(wp.length(acc), 1.0e-20))
            dt_cv = consts.half_support / (q.c + q.mu_max)
            dt_i = wp.min(dt_force, dt_cv)
            # Reading first keeps contention on the single counter low: most threads skip the atomic.
            if dt_i < outputs.dt[0]:
                wp.atomic_min(outputs.dt, 0, dt_i)
        outputs.dvdt[i] = acc
        outputs.drhodt[i] = q.drho

    names = {0: "none", 1: "molteni", 2: "fourtakas"}
    name = f"rates_{names[diffusion]}_{'laminar' if laminar else 'artificial'}{'_adami' if adami_laminar else ''}"
    name += "_mdbc" if mdbc else ""
    name += f"_shape{shape}" if fixed_shape else ""
    # 128 threads: more resident blocks per SM for this register-heavy loop.
    return NeighbourPass(
        name, RatesInputs, RatesOutputs, begin, pair, finish, block_dim=128, boundary_sees_fluid_only=True
    )


# --- summation density ---------------------------------------------------------------------------------


@wp.struct
class DensityInputs:
    """Attributes: floor: the lowest density returned [kg/m^3] (the solver passes rho0; 0 for none)."""

    floor: float


@wp.struct
class DensityOutputs:
    """Attributes: rho: (n,) summation density [kg/m^3]."""

    rho: wp.array[float]


@wp.struct
class DensityParticle:
    x: wp.vec3
    active: bool
    s: float


@wp.func
def _density_begin(i: int, consts: SphConstants, rec: Records, inputs: DensityInputs):
    q = DensityParticle()
    q.x = xyz(rec.x_rho[i])
    q.active = True
    q.s = 0.0
    return q


@wp.func
def _density_pair(
    q: DensityParticle,
    j: int,
    aj: wp.vec4,
    rij: wp.vec3,
    r2: float,
    consts: SphConstants,
    rec: Records,
    inputs: DensityInputs,
    outputs: DensityOutputs,
):
    out = q
    out.s += kernel_w(consts.kernel, wp.sqrt(r2))
    return out


@wp.func
def _density_finish(
    i: int, q: DensityParticle, consts: SphConstants, rec: Records, inputs: DensityInputs, outputs: DensityOutputs
):
    outputs.rho[i] = wp.max(consts.mass * q.s, inputs.floor)


# Summation density rho_i = max(floor, sum_j m_j W_ij) over every particle (self included). The solver passes
# floor = rho0: the clamp (as in SPlisHSPlasH's WCSPH) removes the density deficit of particles with a
# truncated kernel at the free surface and at walls, whose negative pressure would otherwise pull them into
# clumps and through walls.
DENSITY = NeighbourPass("sum_density", DensityInputs, DensityOutputs, _density_begin, _density_pair, _density_finish)


@wp.kernel
def set_density(consts: SphConstants, rho: wp.array[float], x_rho: wp.array[wp.vec4], v_p: wp.array[wp.vec4]):
    """Writes new densities into packed records (keeping each particle's kind)."""
    i = wp.tid()
    a = x_rho[i]
    b = v_p[i]
    a2, b2 = pack_records(consts, xyz(a), xyz(b), rho[i], a[3] > 0.0)
    x_rho[i] = a2
    v_p[i] = b2


# --- time integration ----------------------------------------------------------------------------------


@wp.kernel
def predict_half_step(
    consts: SphConstants,
    x_rho: wp.array[wp.vec4],
    v_p: wp.array[wp.vec4],
    dvdt: wp.array[wp.vec3],
    drhodt: wp.array[float],
    dt: wp.array[float],
    x_rho_out: wp.array[wp.vec4],
    v_p_out: wp.array[wp.vec4],
    reach_out: wp.array[float],
):
    """Symplectic predictor (DualSPHysics): records at t + dt/2 from the rates at t (``dt[0]`` the step [s]).

    ``reach_out[0]`` receives the largest displacement, so the half-step evaluation can reuse the cell
    list built at t by searching that much farther.
    """
    i = wp.tid()
    half_dt = 0.5 * dt[0]
    a = x_rho[i]
    x = xyz(a)
    v = xyz(v_p[i])
    fluid = a[3] > 0.0
    r = wp.abs(a[3]) + half_dt * drhodt[i]
    if fluid:
        dx = half_dt * v
        x = x + dx
        v = v + half_dt * dvdt[i]
        d = wp.length(dx)
        if d > reach_out[0]:
            wp.atomic_max(reach_out, 0, d)
    else:
        r = wp.max(r, consts.rho0)
    a2, b2 = pack_records(consts, x, v, r, fluid)
    x_rho_out[i] = a2
    v_p_out[i] = b2


@wp.kernel
def correct_full_step(
    consts: SphConstants,
    x_rho: wp.array[wp.vec4],
    v_p: wp.array[wp.vec4],
    ids: wp.array[int],
    x_rho_half: wp.array[wp.vec4],
    dvdt_half: wp.array[wp.vec3],
    drhodt_half: wp.array[float],
    dt_step: wp.array[float],
    x_out: wp.array[wp.vec3],
    v_out: wp.array[wp.vec3],
    rho_out: wp.array[float],
    ids_out: wp.array[int],
):
    """Symplectic corrector: v and x from the rates at t + dt/2; rho = rho^n (2 - eps) / (2 + eps)
    (``dt_step[0]`` the step [s])."""
    i = wp.tid()
    dt = dt_step[0]
    a = x_rho[i]
    x = xyz(a)
    v = xyz(v_p[i])
    eps = -drhodt_half[i] / wp.abs(x_rho_half[i][3]) * dt
    r = wp.abs(a[3]) * (2.0 - eps) / (2.0 + eps)
    if a[3] > 0.0:
        v_new = v + dt * dvdt_half[i]
        x_out[i] = wrap_position(consts, x + (0.5 * dt) * (v + v_new))
        v_out[i] = v_new
    else:
        x_out[i] = x
        v_out[i] = wp.vec3(0.0)
        r = wp.max(r, consts.rho0)
    rho_out[i] = r
    ids_out[i] = ids[i]


@wp.kernel
def verlet_step(
    consts: SphConstants,
    x_rho: wp.array[wp.vec4],
    v_p: wp.array[wp.vec4],
    ids: wp.array[int],
    v_prev: wp.array[wp.vec3],
    rho_prev: wp.array[float],
    dvdt: wp.array[wp.vec3],
    drhodt: wp.array[float],
    dt_step: wp.array[float],
    steps: wp.array[int],
    euler_every: int,
    x_out: wp.array[wp.vec3],
    v_out: wp.array[wp.vec3],
    rho_out: wp.array[float],
    ids_out: wp.array[int],
    v_prev_out: wp.array[wp.vec3],
    rho_prev_out: wp.array[float],
):
    """Verlet scheme (Verlet 1967, as in DualSPHysics): one force evaluation per step.

    v^{n+1} = v^{n-1} + 2 dt a^n, rho^{n+1} = rho^{n-1} + 2 dt D^n, x^{n+1} = x^n + dt v^n + dt^2 a^n / 2;
    every ``euler_every`` steps (``steps[0]`` taken so far; to decouple the two interleaved solutions)
    v^{n+1} = v^n + dt a^n and rho^{n+1} = rho^n + dt D^n. ``dt_step[0]`` is the step [s].
    """
    i = wp.tid()
    dt = dt_step[0]
    euler = int(0)
    if steps[0] % euler_every == 0:
        euler = 1
    a = x_rho[i]
    x = xyz(a)
    v = xyz(v_p[i])
    rho = wp.abs(a[3])
    r = float(0.0)
    if euler == 1:
        r = rho + dt * drhodt[i]
    else:
        r = rho_prev[i] + 2.0 * dt * drhodt[i]
    if a[3] > 0.0:
        acc = dvdt[i]
        v_new = wp.vec3(0.0)
        if euler == 1:
            v_new = v + dt * acc
        else:
            v_new = v_prev[i] + (2.0 * dt) * acc
        x_out[i] = wrap_position(consts, x + dt * v + (0.5 * dt * dt) * acc)
        v_out[i] = v_new
    else:
        x_out[i] = x
        v_out[i] = wp.vec3(0.0)
        r = wp.max(r, consts.rho0)
    rho_out[i] = r
    ids_out[i] = ids[i]
    v_prev_out[i] = v
    rho_prev_out[i] = rho


@wp.kernel
def check_fluid(
    consts: SphConstants,
    x: wp.array[wp.vec3],
    v: wp.array[wp.vec3],
    rho: wp.array[float],
    ids: wp.array[int],
    count_out: wp.array[int],
    first_out: wp.array[int],
    speed2_out: wp.array[float],
):
    """Counts fluid particles with a non-finite value or outside the domain, keeping the lowest id of each, and
    those compressed by more than COMPRESSION_LIMIT (rho / rho0 - 1); keeps the largest |v|^2 of the finite ones
    [m^2/s^2].

    ``first_out`` (2,) must hold n_fluid (no particle) before the launch, ``count_out`` (3,) and ``speed2_out``
    zeros.
    """
    i = wp.tid()
    pid = ids[i]
    if pid >= consts.n_fluid:
        return
    xi = x[i]
    vi = v[i]
    s = xi[0] + xi[1] + xi[2] + vi[0] + vi[1] + vi[2] + rho[i]
    if not wp.isfinite(s):
        wp.atomic_add(count_out, CHECK_NONFINITE, 1)
        wp.atomic_min(first_out, CHECK_NONFINITE, pid)
        return
    if not owns(consts, xi):
        return  # a halo copy: its owner counts it
    wp.atomic_max(speed2_out, 0, wp.dot(vi, vi))
    if rho[i] > consts.rho0 * (1.0 + COMPRESSION_LIMIT):
        wp.atomic_add(count_out, CHECK_COMPRESSED, 1)
    if (
        xi[0] < consts.domain_min[0]
        or xi[1] < consts.domain_min[1]
        or xi[2] < consts.domain_min[2]
        or xi[0] > consts.domain_max[0]
        or xi[1] > consts.domain_max[1]
        or xi[2] > consts.domain_max[2]
    ):
        wp.atomic_add(count_out, CHECK_OUTSIDE, 1)
        wp.atomic_min(first_out, CHECK_OUTSIDE, pid)


@wp.kernel
def tait_pressure_of(rho0: wp.float64, b_tait: wp.float64, rho: wp.array[float], p_out: wp.array[float]):
    """p_i = B ((rho_i / rho0)^7 - 1) [Pa], evaluated in float64 and rounded to float32 as the host's
    ``Model.pressure`` is (the step's ``tait_pressure`` is float32 throughout)."""
    i = wp.tid()
    s = wp.float64(rho[i]) / rho0
    s2 = s * s
    p_out[i] = float(b_tait * (s2 * s2 * s2 * s - wp.float64(1.0)))


# --- the force the fluid exerts on each boundary particle (force probes) -------------------------------


@wp.struct
class WallForceOutputs:
    """Attributes: force: (n,) force on each boundary particle from its fluid neighbours [N] (per metre of
    depth in 2D; zero for fluid particles)."""

    force: wp.array[wp.vec3]


@wp.struct
class WallForceParticle:
    x: wp.vec3
    active: bool
    v: wp.vec3
    v_visc: wp.vec3
    rho: float
    p_r2: float
    c: float
    f: wp.vec3


@functools.cache
def wall_force_pass(viscosity: int, wall: int) -> NeighbourPass:
    """The pair forces of the rates pass seen from the wall: for boundary particle b and fluid neighbour f,
    F_b = sum_f m^2 (p_f/rho_f^2 + p_b/rho_b^2 + Pi_fb) grad_f W_fb (minus the fluid's laminar term), the
    negative of what the rates pass gives the fluid from b, so the sum over a body is the force on it."""
    artificial = viscosity == VISCOSITY_ARTIFICIAL
    laminar = viscosity == VISCOSITY_LAMINAR
    adami_laminar = laminar and wall == WALL_ADAMI
    mdbc = wall == WALL_MDBC
    fictitious = adami_laminar or mdbc

    @wp.func
    def begin(i: int, consts: SphConstants, rec: Records, inputs: RatesInputs):
        ai = rec.x_rho[i]
        bi = rec.v_p[i]
        q = WallForceParticle()
        q.x = xyz(ai)
        q.active = ai[3] <= 0.0
        q.v = xyz(bi)
        q.v_visc = q.v
        if wp.static(fictitious):
            if q.active:
                q.v_visc = inputs.wall_velocity[i]
        q.rho = wp.abs(ai[3])
        q.p_r2 = bi[3]
        q.c = sound_speed(consts, q.rho)
        q.f = wp.vec3(0.0)
        return q

    @wp.func
    def pair(
        q: WallForceParticle,
        j: int,
        aj: wp.vec4,
        rij: wp.vec3,
        r2: float,
        consts: SphConstants,
        rec: Records,
        inputs: RatesInputs,
        outputs: WallForceOutputs,
    ):
        out = q
        if aj[3] <= 0.0 or r2 == 0.0:
            return out
        bj = rec.v_p[j]
        rhoj = aj[3]
        r = wp.sqrt(r2)
        dw = kernel_dwdr(consts.kernel, r)
        grad = rij * (dw / r)  # grad_b W_bf = -grad_f W_fb
        vij = q.v_visc - xyz(bj)
        pij = q.p_r2 + bj[3]
        if wp.static(artificial):
            vr = wp.dot(vij, rij)
            if vr < 0.0:
                pij -= monaghan_pi(consts, q.c, q.rho, rhoj, consts.half_support * vr / (r2 + consts.eta2))
        out.f -= (consts.mass * consts.mass * pij) * grad
        if wp.static(laminar):
            out.f += (consts.mass * laminar_factor(consts, q.rho, rhoj, r, r2, dw)) * (q.v_visc - xyz(bj))
        return out

    @wp.func
    def finish(
        i: int, q: WallForceParticle, consts: SphConstants, rec: Records, inputs: RatesInputs, outputs: WallForceOutputs
    ):
        outputs.force[i] = q.f

    name = f"wall_force_{'laminar' if laminar else 'artificial'}{'_adami' if adami_laminar else ''}"
    name += "_mdbc" if mdbc else ""
    return NeighbourPass(name, RatesInputs, WallForceOutputs, begin, pair, finish, boundary_sees_fluid_only=True)
