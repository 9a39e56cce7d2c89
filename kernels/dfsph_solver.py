"""DFSPH's pressure sweeps (:mod:`warp_sph.kernels.dfsph`'s notation): the error pass, which turns each
particle's density error into this sweep's stiffness (relaxed Jacobi or Chebyshev's semi-iteration, ``_step``),
and the velocity correction, which applies the stiffness to the velocities and adds it to the step's sum.

Both are passes over neighbours (``ERROR``, ``CORRECT``), launched in turn by
``warp_sph.schemes.dfsph.Dfsph.solve`` until ``kernels.dfsph.converge`` sets the solver's done flag; both
do nothing once it is set, so a batch of sweeps launched ahead of the host's read of the flag costs only the
launches. They are functions and pass specs only: each pass compiles as its own module in
:mod:`warp_sph.kernels.neighbours`, so this file adds no module of its own.
"""

import warp as wp
from warp_sph.kernels.constants import Records, SphConstants, owns, xyz
from warp_sph.kernels.dfsph import ERROR_SLOTS, RHO_SUM_SCALE, DfsphInputs, DfsphOutputs
from warp_sph.kernels.neighbours import NeighbourPass
from warp_sph.kernels.smoothing import kernel_grad

wp.set_module_options({"enable_backward": False})


# --- the error and its stiffness ------------------------------------------------------------------------------


@wp.struct
class ErrorParticle:
    x: wp.vec3
    active: bool
    fluid: bool
    v: wp.vec3
    rhodot: float


@wp.func
def _solving(inputs: DfsphInputs):
    """The current solver has not converged (its passes then do nothing)."""
    return inputs.done[inputs.solver] == 0


@wp.func
def _step(inputs: DfsphInputs, z: float, k_last: float):
    """The stiffness of this sweep from the Jacobi-scaled residual z = D^-1 e and the last sweep's k: omega z, or
    Chebyshev's semi-iteration (Saad, Iterative Methods for Sparse Linear Systems, 2003, Alg. 12.1)
        d_0 = z_0 / theta,   d_n = rho_n rho_(n-1) d_(n-1) + 2 rho_n / delta z_n,
        rho_n = T_n(s) / T_(n+1)(s) = 1 / (cosh mu + sinh mu tanh(n mu)),   s = cosh mu = theta / delta,
    which reduces every eigencomponent in [theta - delta, theta + delta] by 1 / T_n(s), and any below the
    interval by less, never more than 1."""
    if inputs.chebyshev == 0:
        return inputs.omega * z
    n = inputs.iterations[inputs.solver]
    if n == 0:
        return z / inputs.cheb_theta
    c = inputs.cheb_theta / inputs.cheb_delta
    sh = wp.sqrt(c * c - 1.0)
    rho_n = 1.0 / (c + sh * wp.tanh(float(n) * inputs.cheb_mu))
    rho_last = 1.0 / (c + sh * wp.tanh(float(n - 1) * inputs.cheb_mu))
    return rho_n * rho_last * k_last + 2.0 * rho_n / inputs.cheb_delta * z


@wp.func
def _error_begin(i: int, consts: SphConstants, rec: Records, inputs: DfsphInputs):
    q = ErrorParticle()
    q.x = xyz(rec.x_rho[i])
    q.active = _solving(inputs)
    q.fluid = rec.x_rho[i][3] > 0.0
    q.v = inputs.vel[i]
    q.rhodot = 0.0
    return q


@wp.func
def _error_term(
    q: ErrorParticle, j: int, g: wp.vec3, consts: SphConstants, rec: Records, inputs: DfsphInputs, outputs: DfsphOutputs
):
    out = q
    out.rhodot += consts.mass * wp.dot(q.v - inputs.vel[j], g)
    return out


@wp.func
def _error_pair(
    q: ErrorParticle,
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
    if q.fluid or aj[3] > 0.0:  # walls do not compress each other
        out = _error_term(q, j, kernel_grad(consts.kernel, rij, wp.sqrt(r2)), consts, rec, inputs, outputs)
    return out


@wp.func
def _error_finish(
    i: int, q: ErrorParticle, consts: SphConstants, rec: Records, inputs: DfsphInputs, outputs: DfsphOutputs
):
    if q.active:
        rho = inputs.rho[i]
        rest = consts.rho0
        if inputs.enclosed != 0:
            rest = float(wp.float64(inputs.rho_sum[0]) / wp.float64(RHO_SUM_SCALE)) / wp.max(inputs.n_fluid, 1.0)
        rhodot = q.rhodot
        if inputs.density_weight == 0.0 and rho < inputs.divergence_floor:
            rhodot = 0.0  # a particle short of neighbours (free surface, spray) may converge or diverge freely
        dt = inputs.dt[0]
        e = inputs.density_weight * wp.min(rho - rest, inputs.error_cap) + dt * rhodot
        k = _step(inputs, e * inputs.alpha[i] / (dt * dt * rho), inputs.kappa[i])
        # Projected Jacobi: a negative error may take back pressure applied earlier (the warm start's included)
        # but never make the total negative, so a free surface is never pulled and an over-pressure relaxes.
        total = outputs.kappa_sum[i]
        r = wp.max(e, 0.0)  # the residual of the complementarity problem: compression,
        if total > 0.0 or inputs.enclosed != 0:
            r = wp.abs(e)  # and expansion where pressure pushes (everywhere in an enclosed flow)
        if inputs.enclosed == 0:
            k = wp.max(k, -total)
        outputs.kappa[i] = k
        if q.fluid and owns(consts, q.x):
            wp.atomic_add(outputs.error_sum, i % ERROR_SLOTS, wp.int64(r * RHO_SUM_SCALE))


ERROR = NeighbourPass(
    "dfsph_error",
    DfsphInputs,
    DfsphOutputs,
    _error_begin,
    _error_pair,
    _error_finish,
    boundary_sees_fluid_only=True,
    gradient_pair=_error_term,  # a wall particle's listed neighbours are fluid: the wall-wall test is moot
)


# --- the velocity correction ----------------------------------------------------------------------------------


@wp.struct
class CorrectParticle:
    x: wp.vec3
    active: bool
    k: float
    dv: wp.vec3


@wp.func
def _correct_begin(i: int, consts: SphConstants, rec: Records, inputs: DfsphInputs):
    q = CorrectParticle()
    q.x = xyz(rec.x_rho[i])
    q.active = rec.x_rho[i][3] > 0.0 and _solving(inputs)
    q.k = inputs.kappa[i]
    q.dv = wp.vec3(0.0)
    return q


@wp.func
def _correct_term(
    q: CorrectParticle,
    j: int,
    g: wp.vec3,
    consts: SphConstants,
    rec: Records,
    inputs: DfsphInputs,
    outputs: DfsphOutputs,
):
    out = q
    out.dv -= (consts.mass * (q.k + inputs.kappa[j])) * g
    return out


@wp.func
def _correct_pair(
    q: CorrectParticle,
    j: int,
    aj: wp.vec4,
    rij: wp.vec3,
    r2: float,
    consts: SphConstants,
    rec: Records,
    inputs: DfsphInputs,
    outputs: DfsphOutputs,
):
    return _correct_term(q, j, kernel_grad(consts.kernel, rij, wp.sqrt(r2)), consts, rec, inputs, outputs)


@wp.func
def _correct_finish(
    i: int, q: CorrectParticle, consts: SphConstants, rec: Records, inputs: DfsphInputs, outputs: DfsphOutputs
):
    if q.active:
        outputs.vel[i] = inputs.vel[i] + inputs.dt[0] * q.dv
    # Walls do not move, but their stiffness adds up like the fluid's (the warm start, the projection).
    if inputs.accumulate != 0 and _solving(inputs):
        outputs.kappa_sum[i] = outputs.kappa_sum[i] + inputs.kappa[i]


CORRECT = NeighbourPass(
    "dfsph_correct",
    DfsphInputs,
    DfsphOutputs,
    _correct_begin,
    _correct_pair,
    _correct_finish,
    boundary_sees_fluid_only=True,
    gradient_pair=_correct_term,
)
