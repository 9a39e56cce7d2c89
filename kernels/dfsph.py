"""Divergence-free SPH (Bender & Koschier, SCA 2015; IEEE TVCG 23, 2017): the passes over neighbours and the
per-particle kernels of one step.

Notation as in :mod:`warp_sph.kernels.wcsph` (r_ij = x_i - x_j, grad_i W_ij = r_ij / r W'(r)). Boundary
particles are the project's wall particles (support-thick layers on the scene's lattice: box and tank walls,
mesh shells); each weighs the fluid's mass m. They move only with their wall (velocity v_b, the wall's), and
they take part in the pressure solve as unknowns that do not move (pressure boundaries): a wall particle's own
density error gets a stiffness k_b like a fluid particle's, so the wall pushes back as hard as the fluid
presses. Measured on a still tank (dp = 0.02 m), the two simpler walls fail: a wall term of k_i alone is a wall
of zero pressure (the bottom layer is driven into the floor faster than it falls), and mirroring p_b = p_i
makes the velocity correction the transpose of no density operator, and the sweeps diverge.

Per step, for every particle i (a wall particle's sums run over its fluid neighbours; rho_wall,b is the part
of its density from the wall particles around it, fixed, ``WALL_DENSITY``):
    density            rho_i = sum_j m W_ij (self included) [+ rho_wall,b]
    DFSPH factor       alpha_i = rho_i / (|sum_j m grad W_ij|^2 + sum_{j fluid} |m grad W_ij|^2)   fluid
                       alpha_b = rho_b / max(sum_{j fluid} |m grad W_bj|^2, wall_coupling)        wall
    density change     rhodot_i = sum_j m (v_i - v_j) . grad W_ij
    error              e_i = c (rho_i - rho0) + dt rhodot_i   c = 0: divergence solver, 1: density solver
    stiffness          k_i = omega e_i alpha_i / (dt^2 rho_i)  [m^5/(kg s^2)], a pressure over rho^2
    velocity update    v_i -= dt sum_j m (k_i + k_j) grad W_ij  (fluid i only)
The velocity update is then minus the transpose of the density-change operator, so each solver is a
symmetric positive semi-definite system A k = e, and alpha is its Jacobi diagonal; omega relaxes the sweeps
(``DfsphInputs.omega``, set per scene from the system's largest eigenvalue, ``warp_sph.schemes.dfsph``), and
Chebyshev's semi-iteration accelerates them (``kernels.dfsph_solver._step``: each sweep's k also carries a
multiple of the last sweep's, with coefficients from the sweep's index and the eigenvalue interval; no inner
product, so no reduction beyond the convergence test's; the two sweep passes live in that module).
A wall particle barely reached by fluid has a small diagonal and would take a huge step; ``wall_coupling`` (a
fraction of a fluid particle's diagonal in a full lattice) bounds it. The sum of k over a step is kept
non-negative (projected Jacobi): a negative error takes back pressure applied earlier (the warm start's
included) but never pulls, so a free surface is never pulled back; the convergence test reads the mean of
the complementarity residual over fluid particles (compression, and expansion where pressure still pushes).
The pressure that did the work over the step is p_i = rho_i^2 sum(k_i) over both solvers.

Guards, each measured on the 3D dam break (SPHERIC Test 2, dp = 0.04 m), which without them stopped at 0.35-0.7 s:
    - every Jacobi diagonal has a floor (``wall_coupling`` for walls, ``fluid_coupling`` for fluid), so that a
      particle with one or two neighbours (spray) takes a step like a full lattice's: a lone droplet was thrown
      at 130 m/s, and the short step that followed threw the rest;
    - the divergence solver leaves alone particles below ``divergence_floor`` (free surface, spray; as
      SPlisHSPlasH skips particles short of neighbours): they may converge or part freely;
    - a step corrects at most ``error_cap`` of density excess (the correction's speed is the excess times
      dp / dt);
    - no penetration (``CONTACT``): a fluid particle may close on a wall particle to ``contact`` at most in a
      step. The density constraint alone cannot stop a particle whose neighbourhood stays below rho0 (a droplet
      on a wall: its own, its few neighbours' and the wall's half-space sum to less), so a splash sank into the
      wall layers and left the domain.

Non-pressure forces: gravity and body force, and the laminar viscosity
    a_visc,i = 2 (d + 2) nu sum_j m / rho_j (v_ij . r_ij) / (r^2 + 0.01 h^2) grad W_ij     (Monaghan 2005 form)
explicit, with the viscous time-step bound 0.125 h^2 / nu; optionally XSPH smoothing
    v_i += xsph sum_{j fluid} m / rho_j (v_j - v_i) W_ij                                   (Monaghan 1989)
Here h is ``consts.half_support``.
"""

import functools

import warp as wp
from warp_sph.kernels.constants import Records, SphConstants, owns, wrap_position, xyz
from warp_sph.kernels.neighbours import NeighbourPass
from warp_sph.kernels.smoothing import kernel_grad, kernel_w

wp.set_module_options({"enable_backward": False})

# Indices into the solver counters (``DfsphInputs.solver`` picks one).
DENSITY_SOLVER = wp.constant(0)
DIVERGENCE_SOLVER = wp.constant(1)
# The fixed point of the enclosed flow's density sum (DfsphInputs.rho_sum): 2^-20 kg/m^3, below float32's
# resolution of a density near 1000 kg/m^3 (2^-14), and room for 8e9 particles at 1000 kg/m^3 in an int64.
RHO_SUM_SCALE = wp.constant(1048576.0)
# The error pass's sum is spread over ERROR_SLOTS int64 words (particle i adds to word i mod ERROR_SLOTS) and
# ``converge`` adds them up: on a GPU a million atomics on one word queue behind each other, on 16 they do not. An
# integer sum is exact, so the total, and every sweep count, is the same as on one word.
ERROR_SLOTS = wp.constant(16)


@wp.struct
class DfsphInputs:
    """What the DFSPH passes read besides the records, all in cell order.

    Attributes:
        rho: (n,) summation density [kg/m^3] (a wall particle's: its wall part ``wall_rho`` plus its fluid
            neighbours').
        alpha: (n,) DFSPH factor [m^5/kg] (0 for a wall particle no fluid reaches).
        vel: (n,) velocity [m/s] being corrected (boundary particles: their wall's).
        kappa: (n,) stiffness k [m^5/(kg s^2)] the velocity pass applies.
        wall_rho: (n,) a boundary particle's density from the wall particles around it [kg/m^3] (0 for fluid).
        wall_coupling: the floor of a wall particle's Jacobi diagonal sum_{j fluid} |m grad W_bj|^2 [kg^2/m^8]
            (a fraction of a fluid particle's in a full lattice).
        fluid_coupling: the floor of a fluid particle's Jacobi diagonal [kg^2/m^8] (a smaller fraction).
        done: (2,) int: 1 once a solver has converged this step (its passes then do nothing).
        solver: which solver's ``done`` entry these passes obey (DENSITY_SOLVER or DIVERGENCE_SOLVER).
        density_weight: c in the error (1: density solver, 0: divergence solver); the forces pass reads the
            XSPH coefficient here.
        dt: (1,) the step [s] (on the device, so that a step can be captured: ``warp_sph.clock``).
        accumulate: 1: the velocity pass adds the k it applies to ``DfsphOutputs.kappa_sum`` (0: warm start).
        omega: the Jacobi relaxation (set by ``warp_sph.schemes.dfsph.Dfsph.prepare`` from lambda_max).
        chebyshev: 1: the error pass takes Chebyshev's steps on the eigenvalue interval theta -/+ delta of D^-1 A
            instead of omega's (``kernels.dfsph_solver._step``); 0: omega's.
        cheb_theta, cheb_delta: the interval's centre and half-width (of D^-1 A at dt = 1).
        cheb_mu: acosh(theta / delta).
        iterations: (2,) int: corrections applied so far per solver (``converge``), the Chebyshev step's index.
        enclosed: 1 where every axis is periodic (no free surface can form): the stiffness is not projected to
            k >= 0 (pressure is then defined up to a constant, and negative k is a pressure below the mean), and the
            density error is taken from the mean density ``rho_sum / n_fluid`` instead of rho0 (the sum of
            rho - rho0 over a periodic box is set by the particles' disorder and no velocity can change it).
        rho_sum: (1,) int64: sum of the owned fluid particles' densities in units of 1 / RHO_SUM_SCALE kg/m^3
            (density pass; read when enclosed). Integers, because an integer sum is the same in any order: a
            float sum's atomics would make a GPU run's mean, and so every step after, differ from run to run.
        n_fluid: the number of active fluid particles (the mean's divisor).
        contact: the distance [m] below which a fluid particle may not approach a wall particle (``CONTACT``).
        divergence_floor: the divergence solver leaves alone particles whose density is below this [kg/m^3].
        error_cap: the most density excess rho - rest [kg/m^3] one step corrects (the rest waits for the next):
            the correction's velocity is the excess over rho0 times dp / dt, so a particle squeezed deep into a
            corner would otherwise be thrown, and the shorter step that follows would throw every other one.
    """

    rho: wp.array[float]
    alpha: wp.array[float]
    vel: wp.array[wp.vec3]
    kappa: wp.array[float]
    wall_rho: wp.array[float]
    wall_coupling: float
    fluid_coupling: float
    done: wp.array[int]
    solver: int
    density_weight: float
    dt: wp.array[float]
    accumulate: int
    omega: float
    chebyshev: int
    cheb_theta: float
    cheb_delta: float
    cheb_mu: float
    iterations: wp.array[int]
    enclosed: int
    rho_sum: wp.array[wp.int64]
    n_fluid: float
    contact: float
    error_cap: float
    divergence_floor: float


@wp.struct
class DfsphOutputs:
    """What the DFSPH passes write, in cell order (each pass writes its own entries).

    Attributes:
        rho: (n,) summation density [kg/m^3] (density pass).
        alpha: (n,) DFSPH factor [m^5/kg] (density pass).
        vel: (n,) corrected velocity [m/s] (velocity pass, in place; forces pass, into a second array).
        kappa: (n,) stiffness from the current error (error pass).
        kappa_sum: (n,) stiffness applied so far this step, per solver (velocity pass).
        error_sum: (ERROR_SLOTS,) int64: sum over owned fluid particles of the complementarity residual in units of
            1 / RHO_SUM_SCALE kg/m^3 (error pass; integers for the reason ``rho_sum`` is: the same in any order, so
            that the convergence test, and so the number of sweeps, is the same on every run;
            zeroed by ``converge``).
        force: (n,) the pressure force the fluid exerts on each wall particle [N; N/m in 2D] (``WALL_FORCE``,
            a diagnostic for force probes).
    """

    rho: wp.array[float]
    alpha: wp.array[float]
    vel: wp.array[wp.vec3]
    kappa: wp.array[float]
    kappa_sum: wp.array[float]
    error_sum: wp.array[wp.int64]
    force: wp.array[wp.vec3]


# --- the walls' own density: sum over wall particles of m W ----------------------------------------------------


@wp.struct
class WallDensityInputs:
    """Attributes: ids: (n,) original particle index of each cell-ordered particle."""

    ids: wp.array[int]


@wp.struct
class WallDensityOutputs:
    """Attributes: wall_rho_by_id: (n_model,) by particle id, a boundary particle's density from the wall
    particles around it [kg/m^3]."""

    wall_rho_by_id: wp.array[float]


@wp.struct
class SumParticle:
    x: wp.vec3
    active: bool
    s: float


@wp.func
def _wall_rho_begin(i: int, consts: SphConstants, rec: Records, inputs: WallDensityInputs):
    q = SumParticle()
    q.x = xyz(rec.x_rho[i])
    q.active = rec.x_rho[i][3] < 0.0
    q.s = 0.0
    return q


@wp.func
def _wall_rho_pair(
    q: SumParticle,
    j: int,
    aj: wp.vec4,
    rij: wp.vec3,
    r2: float,
    consts: SphConstants,
    rec: Records,
    inputs: WallDensityInputs,
    outputs: WallDensityOutputs,
):
    out = q
    if aj[3] < 0.0:
        out.s += kernel_w(consts.kernel, wp.sqrt(r2))
    return out


@wp.func
def _wall_rho_finish(
    i: int, q: SumParticle, consts: SphConstants, rec: Records, inputs: WallDensityInputs, outputs: WallDensityOutputs
):
    if q.active:
        outputs.wall_rho_by_id[inputs.ids[i]] = consts.mass * q.s


WALL_DENSITY = NeighbourPass(
    "dfsph_wall_density", WallDensityInputs, WallDensityOutputs, _wall_rho_begin, _wall_rho_pair, _wall_rho_finish
)


# --- density and DFSPH factor --------------------------------------------------------------------------------


@wp.struct
class FactorParticle:
    x: wp.vec3
    active: bool
    fluid: bool
    rho: float
    grad: wp.vec3
    grad2: float


@wp.func
def _factor_begin(i: int, consts: SphConstants, rec: Records, inputs: DfsphInputs):
    q = FactorParticle()
    q.x = xyz(rec.x_rho[i])
    q.active = True
    q.fluid = rec.x_rho[i][3] > 0.0
    q.rho = inputs.wall_rho[i]
    q.grad = wp.vec3(0.0)
    q.grad2 = 0.0
    return q


@wp.func
def _factor_pair(
    q: FactorParticle,
    j: int,
    aj: wp.vec4,
    rij: wp.vec3,
    r2: float,
    consts: SphConstants,
    rec: Records,
    inputs: DfsphInputs,
    outputs: DfsphOutputs,
):
    out = q
    if q.fluid or aj[3] > 0.0:  # a wall particle's wall neighbours are in wall_rho
        r = wp.sqrt(r2)
        out.rho += consts.mass * kernel_w(consts.kernel, r)
        g = consts.mass * kernel_grad(consts.kernel, rij, r)
        out.grad += g
        if aj[3] > 0.0:
            out.grad2 += wp.dot(g, g)
    return out


@wp.func
def _factor_finish(
    i: int, q: FactorParticle, consts: SphConstants, rec: Records, inputs: DfsphInputs, outputs: DfsphOutputs
):
    den = q.grad2  # a wall particle does not move: only its fluid neighbours' corrections change its error
    if q.fluid:
        den += wp.dot(q.grad, q.grad)
    if den > 0.0:
        # A particle with few neighbours (a wall particle barely reached by fluid, a droplet meeting another) has
        # a small diagonal and would take a huge Jacobi step (measured: a lone 3D droplet thrown at 130 m/s by
        # the divergence solver); at least wall_coupling keeps its step within twice a full lattice's. One
        # that no movable neighbour reaches gets no pressure.
        if q.fluid:
            den = wp.max(den, inputs.fluid_coupling)
        else:
            den = wp.max(den, inputs.wall_coupling)
    a = float(0.0)
    if den > 0.0:
        a = q.rho / den  # no neighbour that can move: no pressure
    outputs.rho[i] = wp.max(q.rho, 1.0e-6 * consts.rho0)
    outputs.alpha[i] = a
    if inputs.enclosed != 0 and q.fluid and owns(consts, q.x):
        wp.atomic_add(inputs.rho_sum, 0, wp.int64(q.rho * RHO_SUM_SCALE))


FACTOR = NeighbourPass(
    "dfsph_factor",
    DfsphInputs,
    DfsphOutputs,
    _factor_begin,
    _factor_pair,
    _factor_finish,
    boundary_sees_fluid_only=True,
)


# --- no penetration ---------------------------------------------------------------------------------------


@wp.struct
class ContactParticle:
    x: wp.vec3
    active: bool
    v: wp.vec3


@wp.func
def _contact_begin(i: int, consts: SphConstants, rec: Records, inputs: DfsphInputs):
    q = ContactParticle()
    q.x = xyz(rec.x_rho[i])
    q.active = rec.x_rho[i][3] > 0.0
    q.v = inputs.vel[i]
    return q


@wp.func
def _contact_pair(
    q: ContactParticle,
    j: int,
    aj: wp.vec4,
    rij: wp.vec3,
    r2: float,
    consts: SphConstants,
    rec: Records,
    inputs: DfsphInputs,
    outputs: DfsphOutputs,
):
    out = q
    r_min = inputs.contact
    if aj[3] < 0.0 and r2 < r_min * r_min and r2 > 0.0:
        r = wp.sqrt(r2)
        n = rij / r
        # The step may close the gap to r_min at most; one already closer may not approach further (the pressure
        # solve pushes it out: a push out within one step would throw it at up to r_min / dt).
        need = wp.min(r_min - r, 0.0) / inputs.dt[0]
        approach = wp.dot(out.v - inputs.vel[j], n)
        if approach < need:
            out.v += (need - approach) * n
    return out


@wp.func
def _contact_finish(
    i: int, q: ContactParticle, consts: SphConstants, rec: Records, inputs: DfsphInputs, outputs: DfsphOutputs
):
    if q.active:
        outputs.vel[i] = q.v


CONTACT = NeighbourPass(
    "dfsph_contact",
    DfsphInputs,
    DfsphOutputs,
    _contact_begin,
    _contact_pair,
    _contact_finish,
    boundary_sees_fluid_only=True,
)


# --- the fluid's force on the walls (force probes) -------------------------------------------------------


@wp.struct
class WallForceParticle:
    x: wp.vec3
    active: bool
    k: float
    f: wp.vec3


@wp.func
def _wall_force_begin(i: int, consts: SphConstants, rec: Records, inputs: DfsphInputs):
    q = WallForceParticle()
    q.x = xyz(rec.x_rho[i])
    q.active = rec.x_rho[i][3] < 0.0
    q.k = inputs.kappa[i]
    q.f = wp.vec3(0.0)
    return q


@wp.func
def _wall_force_pair(
    q: WallForceParticle,
    j: int,
    aj: wp.vec4,
    rij: wp.vec3,
    r2: float,
    consts: SphConstants,
    rec: Records,
    inputs: DfsphInputs,
    outputs: DfsphOutputs,
):
    out = q
    if aj[3] > 0.0:
        # Minus the force of the velocity correction on fluid j: m dv_j / dt = -m^2 (k_j + k_b) grad_j W_jb.
        g = kernel_grad(consts.kernel, rij, wp.sqrt(r2))
        out.f -= (consts.mass * consts.mass * (q.k + inputs.kappa[j])) * g
    return out


@wp.func
def _wall_force_finish(
    i: int, q: WallForceParticle, consts: SphConstants, rec: Records, inputs: DfsphInputs, outputs: DfsphOutputs
):
    if q.active:
        outputs.force[i] = q.f


WALL_FORCE = NeighbourPass(
    "dfsph_wall_force",
    DfsphInputs,
    DfsphOutputs,
    _wall_force_begin,
    _wall_force_pair,
    _wall_force_finish,
    boundary_sees_fluid_only=True,
)


# --- non-pressure forces --------------------------------------------------------------------------------------


@wp.struct
class ForceParticle:
    x: wp.vec3
    active: bool
    v: wp.vec3
    acc: wp.vec3
    smooth: wp.vec3


@functools.cache
def forces_pass(laminar: bool, xsph: bool) -> NeighbourPass:
    """Gravity, body force, laminar viscosity (``laminar``) and XSPH smoothing (``xsph``), fixed at compile
    time: v_out = v + dt a + xsph sum (...). Reads ``inputs.vel``, writes ``outputs.vel`` (another array).
    ``inputs.density_weight`` carries the XSPH coefficient."""

    @wp.func
    def begin(i: int, consts: SphConstants, rec: Records, inputs: DfsphInputs):
        q = ForceParticle()
        q.x = xyz(rec.x_rho[i])
        q.active = rec.x_rho[i][3] > 0.0 and wp.static(laminar or xsph)
        q.v = inputs.vel[i]
        q.acc = wp.vec3(0.0)
        q.smooth = wp.vec3(0.0)
        return q

    @wp.func
    def pair(
        q: ForceParticle,
        j: int,
        aj: wp.vec4,
        rij: wp.vec3,
        r2: float,
        consts: SphConstants,
        rec: Records,
        inputs: DfsphInputs,
        outputs: DfsphOutputs,
    ):
        out = q
        vol = consts.mass / inputs.rho[j]
        vij = q.v - inputs.vel[j]
        r = wp.sqrt(r2)
        if wp.static(laminar):
            h2 = consts.half_support * consts.half_support
            g = kernel_grad(consts.kernel, rij, r)
            out.acc += (vol * wp.dot(vij, rij) / (r2 + 0.01 * h2)) * g
        if wp.static(xsph):
            if aj[3] > 0.0:
                out.smooth -= (vol * kernel_w(consts.kernel, r)) * vij
        return out

    @wp.func
    def finish(
        i: int, q: ForceParticle, consts: SphConstants, rec: Records, inputs: DfsphInputs, outputs: DfsphOutputs
    ):
        v = inputs.vel[i]
        if rec.x_rho[i][3] > 0.0:
            a = consts.gravity + consts.body_force
            if wp.static(laminar):
                a += (2.0 * float(consts.dimensions + 2) * consts.nu) * q.acc
            v = v + inputs.dt[0] * a
            if wp.static(xsph):
                v += inputs.density_weight * q.smooth
        outputs.vel[i] = v

    name = "dfsph_forces" + ("_laminar" if laminar else "") + ("_xsph" if xsph else "")
    return NeighbourPass(name, DfsphInputs, DfsphOutputs, begin, pair, finish)


# --- per-particle kernels -------------------------------------------------------------------------------------


@wp.kernel
def start_step(
    rec: Records,
    ids: wp.array[int],
    kappa_by_id: wp.array2d[float],
    wall_rho_by_id: wp.array[float],
    warm: float,
    vel_out: wp.array[wp.vec3],
    kappa_sum_out: wp.array2d[float],
    wall_rho_out: wp.array[float],
):
    """Cell-ordered velocities (walls: their own), walls' own density and ``warm`` times the previous step's
    stiffness sums by id (the solvers' warm start; row 0 density, row 1 divergence)."""
    i = wp.tid()
    pid = ids[i]
    vel_out[i] = xyz(rec.v_p[i])
    wall_rho_out[i] = wall_rho_by_id[pid]
    kappa_sum_out[0, i] = warm * kappa_by_id[0, pid]
    kappa_sum_out[1, i] = warm * kappa_by_id[1, pid]


@wp.kernel
def converge(
    solver: int,
    n_fluid: float,
    rho0: float,
    tolerance: float,
    min_iterations: int,
    max_iterations: int,
    error_sum: wp.array[wp.int64],
    iterations: wp.array[int],
    error: wp.array[float],
    done: wp.array[int],
    go_out: wp.array[int],
):
    """One thread, after each error pass of ``solver``: marks the solver done once the mean error over ``n_fluid``
    particles, relative to rho0, is at most ``tolerance`` after at least ``min_iterations`` corrections, or after
    ``max_iterations``; otherwise counts the correction that follows. Zeroes ``error_sum`` for the next pass.
    ``go_out`` is the loop condition of a captured solve (``wp.capture_while``): 0 once done."""
    total = wp.int64(0)
    for k in range(wp.static(ERROR_SLOTS)):
        total += error_sum[k]
        error_sum[k] = wp.int64(0)
    if done[solver] != 0:
        go_out[0] = 0
        return
    it = iterations[solver]  # corrections applied so far
    mean = float(wp.float64(total) / wp.float64(RHO_SUM_SCALE)) / (wp.max(n_fluid, 1.0) * rho0)
    error[solver] = mean
    if (it >= min_iterations and mean <= tolerance) or it >= max_iterations:
        done[solver] = 1
        go_out[0] = 0
    else:
        iterations[solver] = it + 1  # the correction that follows


@wp.kernel
def step_bound(
    speed2: wp.array[float], strain2: wp.array[float], dp: float, strain_over_cfl: float, bound_out: wp.array[float]
):
    """One thread, after a step: the next step's bound [s] such that dt = min(cfl bound, dt_max, viscous dt)
    (``kernels.clock.clock_end``, ``Dfsph.stable_dt``): dp / max |v|, and with particle shifting (``strain_over_cfl``
    = SHIFT_STRAIN / cfl > 0) at most that over max |S|; 1e30 while nothing moves; a non-finite speed stays
    non-finite (a blow-up must stop the run, not take the longest step)."""
    s = speed2[0]
    b = float(1.0e30)
    if s > 0.0:
        b = dp / wp.sqrt(s)
    if strain_over_cfl > 0.0:
        e = strain2[0]
        if e > 0.0:
            b = wp.min(b, strain_over_cfl / wp.sqrt(e))
    if not wp.isfinite(s):
        b = s
    bound_out[0] = b


@wp.kernel
def tally_step(iterations: wp.array[int], error: wp.array[float], tally_out: wp.array[wp.float64]):
    """One thread, after a step: the run's sums of density iterations, divergence iterations and the density
    solver's final mean error (``Dfsph.stats``, read by the host only when asked)."""
    tally_out[0] = tally_out[0] + wp.float64(iterations[0])
    tally_out[1] = tally_out[1] + wp.float64(iterations[1])
    tally_out[2] = tally_out[2] + wp.float64(error[0])


@wp.kernel
def finish_step(
    consts: SphConstants,
    rec: Records,
    ids: wp.array[int],
    vel: wp.array[wp.vec3],
    rho: wp.array[float],
    kappa_sum: wp.array2d[float],
    dt: wp.array[float],
    x_out: wp.array[wp.vec3],
    v_out: wp.array[wp.vec3],
    rho_out: wp.array[float],
    ids_out: wp.array[int],
    kappa_by_id_out: wp.array2d[float],
    speed2_out: wp.array[float],
):
    """x^{n+1} = x^n + dt[0] v^{n+1} for fluid particles (walls stay: their motion moves them), the state in cell
    order, the stiffness sums by id for the next warm start, and the largest |v|^2 of owned fluid [m^2/s^2]."""
    i = wp.tid()
    a = rec.x_rho[i]
    pid = ids[i]
    x = xyz(a)
    v = xyz(rec.v_p[i])
    if a[3] > 0.0:
        v = vel[i]
        x = wrap_position(consts, x + dt[0] * v)
        if owns(consts, x):
            wp.atomic_max(speed2_out, 0, wp.dot(v, v))
    x_out[i] = x
    v_out[i] = v
    rho_out[i] = rho[i]
    ids_out[i] = pid
    kappa_by_id_out[0, pid] = kappa_sum[0, i]
    kappa_by_id_out[1, pid] = kappa_sum[1, i]


@wp.kernel
def pressure_by_id(rho: wp.array[float], ids: wp.array[int], kappa_by_id: wp.array2d[float], p_out: wp.array[float]):
    """p_i = rho_i^2 (k_density + k_divergence) [Pa], in state order."""
    i = wp.tid()
    pid = ids[i]
    r = rho[i]
    p_out[i] = r * r * (kappa_by_id[0, pid] + kappa_by_id[1, pid])


@wp.kernel
def sum_solvers(kappa_sum: wp.array2d[float], kappa_out: wp.array[float]):
    """k_i = k_density,i + k_divergence,i [m^5/(kg s^2)]: the stiffness both solvers applied over the step (cell
    order)."""
    i = wp.tid()
    kappa_out[i] = kappa_sum[0, i] + kappa_sum[1, i]
