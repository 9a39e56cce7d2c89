"""Optional per-step corrections to the WCSPH pass of :mod:`warp_sph.kernels.wcsph`, as neighbour passes.

    WALLS   Adami et al. (2012) wall particles, before each rates pass (``boundary_model: adami``)
    SHIFT   particle shifting after each step (``solver.shifting``)

Each is its own compiled kernel (see :mod:`warp_sph.kernels.neighbours`), so scenes that use neither never
compile them.
"""

import warp as wp
from warp_sph.kernels.constants import (
    Records,
    SphConstants,
    pack_records,
    tait_density,
    tait_pressure,
    wrap_position,
    xyz,
)
from warp_sph.kernels.neighbours import NeighbourPass
from warp_sph.kernels.smoothing import kernel_dwdr, kernel_w

# --- Adami walls ---------------------------------------------------------------------------------------


@wp.struct
class WallInputs:
    """Attributes:
    body_acceleration: g + body force [m/s^2], the acceleration the fluid's pressure balances at a wall at rest.
    moving: 1 when walls move: a moving wall's own acceleration is subtracted (the arrays below are read).
    ids: (n,) original ids of the records (cell order).
    body: (n_boundary,) moving body of each boundary particle by id - n_fluid, -1 for walls at rest.
    acceleration: (bodies,) linear acceleration of each moving body [m/s^2].
    omega: (bodies,) angular velocity [rad/s].
    alpha: (bodies,) angular acceleration [rad/s^2].
    centre: (bodies,) where the centre of rotation is now [m].
    """

    body_acceleration: wp.vec3
    moving: int
    ids: wp.array[int]
    body: wp.array[int]
    acceleration: wp.array[wp.vec3]
    omega: wp.array[wp.vec3]
    alpha: wp.array[wp.vec3]
    centre: wp.array[wp.vec3]


@wp.func
def wall_acceleration(i: int, x: wp.vec3, consts: SphConstants, inputs: WallInputs):
    """The rigid-body acceleration a + alpha x r + omega x (omega x r) of boundary record i at x (r from the
    body's centre of rotation) [m/s^2]; zero for walls at rest."""
    out = wp.vec3(0.0)
    if inputs.moving != 0:
        k = inputs.body[inputs.ids[i] - consts.n_fluid]
        if k >= 0:
            r = x - inputs.centre[k]
            w = inputs.omega[k]
            out = inputs.acceleration[k] + wp.cross(inputs.alpha[k], r) + wp.cross(w, wp.cross(w, r))
    return out


@wp.struct
class WallOutputs:
    """Attributes: wall_velocity: (n,) fictitious no-slip velocity of boundary particles [m/s]."""

    wall_velocity: wp.array[wp.vec3]


@wp.struct
class WallParticle:
    x: wp.vec3
    active: bool
    sum_w: float
    sum_p: float
    sum_rho_r: wp.vec3
    sum_v: wp.vec3
    v_wall: wp.vec3


@wp.func
def _walls_begin(i: int, consts: SphConstants, rec: Records, inputs: WallInputs):
    ai = rec.x_rho[i]
    q = WallParticle()
    q.x = xyz(ai)
    q.active = ai[3] <= 0.0
    q.sum_w = 0.0
    q.sum_p = 0.0
    q.sum_rho_r = wp.vec3(0.0)
    q.sum_v = wp.vec3(0.0)
    q.v_wall = xyz(rec.v_p[i])
    return q


@wp.func
def _walls_pair(
    q: WallParticle,
    j: int,
    aj: wp.vec4,
    rij: wp.vec3,
    r2: float,
    consts: SphConstants,
    rec: Records,
    inputs: WallInputs,
    outputs: WallOutputs,
):
    out = q
    if aj[3] <= 0.0:
        return out
    w = kernel_w(consts.kernel, wp.sqrt(r2))
    out.sum_w += w
    out.sum_p += tait_pressure(consts, aj[3]) * w
    out.sum_rho_r += (aj[3] * w) * rij
    out.sum_v += xyz(rec.v_p[j]) * w
    return out


@wp.func
def _walls_finish(
    i: int, q: WallParticle, consts: SphConstants, rec: Records, inputs: WallInputs, outputs: WallOutputs
):
    if not q.active:
        return
    pw = float(0.0)
    vw = wp.vec3(0.0)
    if q.sum_w > 0.0:
        g = inputs.body_acceleration - wall_acceleration(i, q.x, consts, inputs)
        pw = wp.max(0.0, (q.sum_p + wp.dot(g, q.sum_rho_r)) / q.sum_w)
        vw = 2.0 * q.v_wall - q.sum_v / q.sum_w
    a, b = pack_records(consts, q.x, q.v_wall, tait_density(consts, pw), False)
    rec.x_rho[i] = a
    rec.v_p[i] = b
    outputs.wall_velocity[i] = vw


# Generalised wall boundary (Adami, Hu & Adams 2012): boundary records from their fluid neighbours.
# For boundary particle w with fluid neighbours f and a_w the wall's own acceleration (zero at rest):
#     p_w = max(0, (sum_f p_f W_wf + (g + f - a_w) . sum_f rho_f (x_w - x_f) W_wf) / sum_f W_wf)
#     rho_w = rho0 (p_w / B + 1)^(1/7)             (the Tait equation inverted)
#     v_w = 2 v_wall - sum_f v_f W_wf / sum_f W_wf  (no slip: the velocity mirrors the fluid's about the
#                                                   wall's own velocity, zero for walls at rest)
# (g + f: ``inputs.body_acceleration``, gravity and the body force; a_w = a + alpha x r + omega x (omega x r)
# of the wall's rigid motion, ``wall_acceleration``). Boundary particles without fluid neighbours get p_w = 0
# and v_w = 0. The clamp p_w >= 0 keeps walls from pulling fluid (as the dynamic boundary's rho >= rho0).
# Rewrites boundary records' density and pressure in place (their velocity stays the wall's own) and writes
# v_w; it reads fluid records only, so the launch has no race.
WALLS = NeighbourPass(
    "extrapolate_walls",
    WallInputs,
    WallOutputs,
    _walls_begin,
    _walls_pair,
    _walls_finish,
    boundary_sees_fluid_only=True,
)


# --- particle shifting ---------------------------------------------------------------------------------


@wp.struct
class ShiftInputs:
    """Attributes:
    dt: (1,) the step just taken [s].
    mode: SHIFT_MOVE moves the particles; SHIFT_AND_STRAIN also records the largest strain rate
        (``ShiftOutputs.strain2``); SHIFT_STRAIN_ONLY records it and moves nothing.
    """

    dt: wp.array[float]
    mode: int


@wp.struct
class ShiftOutputs:
    """Attributes: x: (n,) positions after the step [m], shifted in place; v: (n,) velocities [m/s],
    corrected in place (both in the records' cell order); strain2: (1,) the largest |S|^2 over fluid particles,
    S = (grad v + grad v^T) / 2 at the step's start [1/s^2] (atomic max; read only in the strain modes)."""

    x: wp.array[wp.vec3]
    v: wp.array[wp.vec3]
    strain2: wp.array[float]


SHIFT_MOVE = wp.constant(0)
SHIFT_AND_STRAIN = wp.constant(1)
SHIFT_STRAIN_ONLY = wp.constant(2)


@wp.struct
class ShiftParticle:
    x: wp.vec3
    active: bool
    v: wp.vec3
    grad_v: wp.mat33
    grad_c: wp.vec3
    shift_sum: wp.vec3
    div: float


@wp.func
def _shift_begin(i: int, consts: SphConstants, rec: Records, inputs: ShiftInputs):
    ai = rec.x_rho[i]
    q = ShiftParticle()
    q.x = xyz(ai)
    q.active = ai[3] > 0.0
    q.v = xyz(rec.v_p[i])
    q.grad_v = wp.mat33(0.0)
    q.grad_c = wp.vec3(0.0)
    q.shift_sum = wp.vec3(0.0)
    q.div = 0.0
    return q


@wp.func
def _shift_pair(
    q: ShiftParticle,
    j: int,
    aj: wp.vec4,
    rij: wp.vec3,
    r2: float,
    consts: SphConstants,
    rec: Records,
    inputs: ShiftInputs,
    outputs: ShiftOutputs,
):
    out = q
    if r2 == 0.0:
        return out
    r = wp.sqrt(r2)
    vol_j = consts.mass / wp.abs(aj[3])
    grad = rij * (kernel_dwdr(consts.kernel, r) / r) * vol_j
    s = kernel_w(consts.kernel, r) / consts.w_dp
    s2 = s * s
    out.grad_c += grad
    out.shift_sum += (1.0 + 0.2 * s2 * s2) * grad
    out.div += wp.dot(rij, grad)
    out.grad_v += wp.outer(xyz(rec.v_p[j]) - q.v, grad)
    return out


@wp.func
def _shift_finish(
    i: int, q: ShiftParticle, consts: SphConstants, rec: Records, inputs: ShiftInputs, outputs: ShiftOutputs
):
    if not q.active:
        return
    if inputs.mode != SHIFT_MOVE:
        strain = 0.5 * (q.grad_v + wp.transpose(q.grad_v))
        wp.atomic_max(outputs.strain2, 0, wp.ddot(strain, strain))
        if inputs.mode == SHIFT_STRAIN_ONLY:
            return
    dr = -(consts.shift * consts.half_support * consts.c0 * inputs.dt[0]) * q.shift_sum
    if q.div > -0.9 * float(consts.dimensions):
        # Free-surface region: drop the component along the surface normal (-grad C).
        n = wp.normalize(q.grad_c)
        dr = dr - wp.dot(dr, n) * n
    cap = 0.05 * consts.kernel.support
    length = wp.length(dr)
    if length > cap:
        dr = dr * (cap / length)
    outputs.x[i] = wrap_position(consts, outputs.x[i] + dr)
    # The particle now samples the flow at its new place: v += (dr . grad) v, to first order.
    outputs.v[i] = outputs.v[i] + q.grad_v * dr


# Particle shifting (Fickian, as in delta+-SPH: Lind et al. 2012, Sun et al. 2017) after a step. Moves fluid
# particle i down the gradient of particle concentration, evaluated at the step's start (``rec``, the
# cell-ordered records the step's rates used; ``outputs.x`` is the new state in that order):
#     dr_i = -A h c0 dt sum_j (1 + 0.2 (W_ij / W(dp))^4) grad_i W_ij V_j
# (A h c0 dt = CFL Ma (2h)^2 of Sun et al. with A = 4 Ma.) The (W_ij / W(dp))^4 term repels particles closer
# than dp, which keeps them off the clumped lines that tensile instability draws. Near a free surface (kernel
# divergence of position sum_j V_j r_ij . grad W_ij above -0.9 d, the truncated support) only the component
# tangent to the surface is kept, so the fluid does not expand. The shift is capped at 5 % of the support per
# step, so one bad step cannot throw a particle. The velocity is carried to the new place to first order,
# v_i += (grad v)_i dr_i with (grad v)_i = sum_j (v_j - v_i) (x) grad_i W_ij V_j; without it shifting
# diffuses momentum.
SHIFT = NeighbourPass("shift_particles", ShiftInputs, ShiftOutputs, _shift_begin, _shift_pair, _shift_finish)
