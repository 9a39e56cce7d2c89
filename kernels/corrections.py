"""Optional per-step corrections to the WCSPH pass of :mod:`warp_sph.kernels.wcsph`, as neighbour passes.

    WALLS   Adami et al. (2012) wall particles, before each rates pass (``boundary_model: adami``)
    MDBC    modified dynamic boundary (English et al. 2022), before each rates pass (``boundary_model: mdbc``)
    GUARD   no penetration: after each step, no fluid particle closes on a wall particle below a distance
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
    rotation: (bodies,) each moving body's rotation since t = 0 (mDBC: its ghost offsets turn with it).
    ghost: (n_boundary,) offset from each boundary particle (by id - n_fluid) to its ghost node at t = 0 [m]
        (mDBC; one unused entry otherwise).
    slip: MDBC_NOSLIP or MDBC_FREESLIP (mDBC): the wall velocity the viscous terms see.
    """

    body_acceleration: wp.vec3
    moving: int
    ids: wp.array[int]
    body: wp.array[int]
    acceleration: wp.array[wp.vec3]
    omega: wp.array[wp.vec3]
    alpha: wp.array[wp.vec3]
    centre: wp.array[wp.vec3]
    rotation: wp.array[wp.mat33]
    ghost: wp.array[wp.vec3]
    slip: int


MDBC_NOSLIP = wp.constant(0)
MDBC_FREESLIP = wp.constant(1)
MDBC_SLIP = {"noslip": 0, "freeslip": 1}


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
def _write_wall(
    i: int,
    consts: SphConstants,
    x: wp.vec3,
    v_wall: wp.vec3,
    rho: float,
    vw: wp.vec3,
    rec: Records,
    outputs: WallOutputs,
):
    """A wall model's result for boundary particle i: its record (position, its own velocity, density ``rho``
    [kg/m^3]) and the velocity ``vw`` [m/s] the viscous terms see. Shared by the Adami and mDBC passes."""
    a, b = pack_records(consts, x, v_wall, rho, False)
    rec.x_rho[i] = a
    rec.v_p[i] = b
    outputs.wall_velocity[i] = vw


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
    _write_wall(i, consts, q.x, q.v_wall, tait_density(consts, pw), vw, rec, outputs)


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


# --- modified dynamic boundary (mDBC) -------------------------------------------------------------------

# Below this |det A| the ghost node's neighbourhood is too one-sided for the first-order correction, and its
# density is the Shepard mean (DualSPHysics' threshold).
MDBC_DET_MIN = wp.constant(1.0e-3)


@wp.struct
class MdbcNode:
    x: wp.vec3
    active: bool
    offset: wp.vec3
    v_wall: wp.vec3
    a: wp.mat44
    m_w: float
    m_grad: wp.vec3
    v_w: wp.vec3


@wp.func
def ghost_offset(i: int, consts: SphConstants, inputs: WallInputs):
    """Boundary record i's offset to its ghost node now [m]: the offset at t = 0, turned with its body."""
    b = inputs.ids[i] - consts.n_fluid
    g = inputs.ghost[b]
    if inputs.moving != 0:
        k = inputs.body[b]
        if k >= 0:
            g = inputs.rotation[k] * g
    return g


@wp.func
def _mdbc_begin(i: int, consts: SphConstants, rec: Records, inputs: WallInputs):
    ai = rec.x_rho[i]
    q = MdbcNode()
    q.active = ai[3] <= 0.0
    q.offset = wp.vec3(0.0)
    if q.active:
        q.offset = ghost_offset(i, consts, inputs)
    # The loop gathers the neighbours of the ghost node, not of the particle.
    q.x = wrap_position(consts, xyz(ai) + q.offset)
    q.v_wall = xyz(rec.v_p[i])
    q.a = wp.mat44(0.0)
    q.m_w = 0.0
    q.m_grad = wp.vec3(0.0)
    q.v_w = wp.vec3(0.0)
    return q


@wp.func
def _mdbc_pair(
    q: MdbcNode,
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
    r = wp.sqrt(r2)
    w = kernel_w(consts.kernel, r)
    grad = wp.vec3(0.0)
    if r > 0.0:
        grad = rij * (kernel_dwdr(consts.kernel, r) / r)
    vol = consts.mass / aj[3]
    # Rows: W and grad W; columns: 1 and x_j - x_g = -r_ij (the linear field's terms).
    out.a += vol * wp.mat44(
        w, -w * rij[0], -w * rij[1], -w * rij[2],
        grad[0], -grad[0] * rij[0], -grad[0] * rij[1], -grad[0] * rij[2],
        grad[1], -grad[1] * rij[0], -grad[1] * rij[1], -grad[1] * rij[2],
        grad[2], -grad[2] * rij[0], -grad[2] * rij[1], -grad[2] * rij[2],
    )  # fmt: skip
    out.m_w += consts.mass * w
    out.m_grad += consts.mass * grad
    out.v_w += (vol * w) * xyz(rec.v_p[j])
    return out


@wp.func
def mdbc_density(consts: SphConstants, q: MdbcNode):
    """The wall particle's density [kg/m^3] from its ghost node's sums (see ``MDBC``), at least rho0."""
    a = q.a
    if consts.dimensions == 2:
        a[3, 3] = 1.0  # no z: the system is 3 x 3
    shepard = a[0, 0]
    rho = consts.rho0
    det = wp.determinant(a)
    if wp.abs(det) >= MDBC_DET_MIN:
        s = wp.inverse(a) * wp.vec4(q.m_w, q.m_grad[0], q.m_grad[1], q.m_grad[2])
        # rho_b = rho_g + (x_b - x_g) . grad rho_g, x_b - x_g = -offset
        rho = s[0] - (q.offset[0] * s[1] + q.offset[1] * s[2] + q.offset[2] * s[3])
    elif shepard > 0.0:
        rho = q.m_w / shepard
    return wp.max(rho, consts.rho0)


@wp.func
def _mdbc_finish(i: int, q: MdbcNode, consts: SphConstants, rec: Records, inputs: WallInputs, outputs: WallOutputs):
    if not q.active:
        return
    rho = mdbc_density(consts, q)
    vw = q.v_wall
    if q.a[0, 0] > 0.0:
        v_ghost = q.v_w / q.a[0, 0]
        if inputs.slip == MDBC_NOSLIP:
            vw = 2.0 * q.v_wall - v_ghost
        else:
            n = wp.vec3(0.0)
            if wp.length(q.offset) > 0.0:
                n = wp.normalize(q.offset)
            vw = v_ghost - (2.0 * wp.dot(v_ghost - q.v_wall, n)) * n
    _write_wall(i, consts, xyz(rec.x_rho[i]), q.v_wall, rho, vw, rec, outputs)


# Modified dynamic boundary conditions (English, Dominguez, Vacondio, Crespo, Stansby, Lind, Chiapponi &
# Gomez-Gesteira 2022, Comp. Part. Mech. 9:1-15). Boundary particle b at x_b has a ghost node x_g = x_b + g_b,
# mirrored through the wall face (``warp_sph.walls``). At x_g the first-order corrected interpolation of the fluid
# density (Liu & Liu 2006) solves, over fluid neighbours j of the ghost node (V_j = m / rho_j, W = W(x_g - x_j)),
#     [ sum V W      sum V (x_j - x_g)^T W     ] [ rho_g      ]   [ sum m W      ]
#     [ sum V gradW  sum V gradW (x_j - x_g)^T ] [ grad rho_g ] = [ sum m gradW  ]
# which reproduces a linear density field exactly; then rho_b = rho_g + (x_b - x_g) . grad rho_g, the density
# extrapolated back along the normal, so a wall particle reads the hydrostatic pressure of its own depth. Where
# |det A| < MDBC_DET_MIN (a ghost node at the free surface or in a thin film), rho_g is the Shepard mean
# sum m W / sum V W and rho_b = rho_g; with no fluid neighbour, rho0. rho_b >= rho0, so walls never pull fluid
# (as the dynamic boundary's). The wall's velocity stays its own in the records (continuity sees it); the
# viscous terms see ``wall_velocity``: noslip 2 v_wall - v_g, freeslip v_g with its normal part mirrored,
# v_g - 2 ((v_g - v_wall) . n) n, v_g the ghost node's Shepard velocity. It reads fluid records only and
# rewrites boundary ones, so the launch has no race.
MDBC = NeighbourPass(
    "mdbc_walls",
    WallInputs,
    WallOutputs,
    _mdbc_begin,
    _mdbc_pair,
    _mdbc_finish,
    boundary_sees_fluid_only=True,
)


# --- no penetration ----------------------------------------------------------------------------------------


@wp.struct
class GuardInputs:
    """Attributes: contact: the closest a fluid particle may come to a wall particle in a step [m]
    (``contact_distance``); x, v: (n,) the new state's positions [m] and velocities [m/s] in the records' cell
    order (the arrays ``GuardOutputs`` corrects)."""

    contact: float
    x: wp.array[wp.vec3]
    v: wp.array[wp.vec3]


@wp.struct
class GuardOutputs:
    """Attributes: x: (n,) positions after the step [m], corrected in place; v: (n,) velocities after the step
    [m/s], corrected in place (both in the records' cell order)."""

    x: wp.array[wp.vec3]
    v: wp.array[wp.vec3]


@wp.struct
class GuardParticle:
    x: wp.vec3
    active: bool
    dx: wp.vec3
    v: wp.vec3
    hit: bool


@wp.func
def _step_displacement(consts: SphConstants, x_new: wp.vec3, x_old: wp.vec3):
    """x_new - x_old, to the nearest image along periodic axes (x_new is wrapped into the domain)."""
    d = x_new - x_old
    for a in range(3):
        if consts.period[a] > 0.0:
            d[a] = d[a] - consts.period[a] * wp.round(d[a] / consts.period[a])
    return d


@wp.func
def _guard_begin(i: int, consts: SphConstants, rec: Records, inputs: GuardInputs):
    q = GuardParticle()
    q.x = xyz(rec.x_rho[i])
    q.active = rec.x_rho[i][3] > 0.0
    q.dx = wp.vec3(0.0)
    q.v = wp.vec3(0.0)
    q.hit = False
    if q.active:
        q.dx = _step_displacement(consts, inputs.x[i], q.x)
        q.v = inputs.v[i]
    return q


@wp.func
def _guard_pair(
    q: GuardParticle,
    j: int,
    aj: wp.vec4,
    rij: wp.vec3,
    r2: float,
    consts: SphConstants,
    rec: Records,
    inputs: GuardInputs,
    outputs: GuardOutputs,
):
    out = q
    if aj[3] > 0.0 or r2 == 0.0:
        return out
    r_min = inputs.contact
    r_new = rij + out.dx
    d2 = wp.dot(r_new, r_new)
    if d2 >= r_min * r_min:
        return out
    out.hit = True
    d = wp.sqrt(d2)
    n = r_new / wp.max(d, 1.0e-12)
    # The step may close the gap to r_min at most; one already closer may not approach further (pushing it out to
    # r_min at once would throw it).
    target = wp.min(r_min, wp.sqrt(r2))
    if d < target:
        out.dx += (target - d) * n
    approach = wp.dot(out.v - xyz(rec.v_p[j]), n)
    if approach < 0.0:
        out.v -= approach * n
    return out


@wp.func
def _guard_finish(
    i: int, q: GuardParticle, consts: SphConstants, rec: Records, inputs: GuardInputs, outputs: GuardOutputs
):
    if q.hit:  # untouched particles keep their new state bit for bit
        outputs.x[i] = wrap_position(consts, q.x + q.dx)
        outputs.v[i] = q.v


def contact_distance(dimensions: int, dp: float) -> float:
    """The closest a fluid particle may come to a wall particle [m]: CONTACT_FACTOR sqrt(d) dp / 2, the distance from
    a wall's lattice at which the deepest hollow between its particles (the centre of a square of them in 3D, the
    midpoint of two in 2D) meets the wall's face, with 6 % to spare. At rest the first fluid layer sits 1 dp from the
    wall's first layer (0.75 dp in 2D, 0.92 dp in 3D)."""
    return CONTACT_FACTOR * 0.5 * float(dimensions) ** 0.5 * dp


CONTACT_FACTOR = 1.06

# No penetration, after each step (both schemes' walls; DFSPH applies the same rule to the velocity before its
# advection, ``kernels.dfsph.CONTACT``). For fluid particle i with new position x_i' and wall neighbour j (its
# position at the step's start; the records of the step's start), r' = x_i' - x_j: where |r'| < r_min
# (``contact_distance``), x_i' moves out along r' to min(r_min, |r_ij|), so a step closes the gap to r_min at most
# and one that starts closer does not approach further; and the velocity loses its part towards j,
# v_i -= min(0, (v_i - v_j) . n) n. Walls, whatever their model, hold a fluid whose pressure pushes it off them; a
# splash whose pressure is about zero (a thin jet, spray) and reaches a wall at speed is held only by this guard,
# which never acts on water the walls hold. Reads only fluid particle i's own slot of the new state and the start's
# wall records, and writes i's slot alone, so the launch has no race.
GUARD = NeighbourPass(
    "wall_guard", GuardInputs, GuardOutputs, _guard_begin, _guard_pair, _guard_finish, boundary_sees_fluid_only=True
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
