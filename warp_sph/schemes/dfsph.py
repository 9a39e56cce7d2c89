"""Divergence-free SPH (``solver.scheme: dfsph``; Bender & Koschier 2015, 2017): one step is the pipeline

    neighbours (sort by cell, pack records) -> density and factor
    -> divergence solver (warm-started) -> non-pressure forces -> density solver (warm-started)
    -> no penetration (contact) -> advect [-> particle shifting]

with one neighbour search per step, in SPlisHSPlasH's order: the divergence solver makes the velocity of the
step's start divergence-free at the step's positions, the density solver makes the predicted density of the
step's end the rest density. The time step follows the CFL condition on the fastest fluid particle (not the
sound speed): dt = cfl dp / max |v|, at most ``solver.dt_max``, the laminar viscosity's bound and, with particle
shifting, SHIFT_STRAIN / max |strain rate|.

The solvers' iterations are Jacobi sweeps of two passes over neighbours (the error and its stiffness, then
the velocity correction), accelerated by Chebyshev's semi-iteration (CHEBYSHEV_CONDITION); their mean-error
reduction and the convergence test stay on the device (a one-thread kernel sets a done flag that the following
passes obey). Stepped from the host, the host reads the flag only after a batch of iterations (``min_iterations +
1`` sweeps, then 2, 4, 8, ...): a converged solver's extra sweeps cost a launch each, not a round trip per
iteration. On the device clock (``warp_sph.clock``, the default on a GPU) each solve is a device loop on the flag
and the host reads nothing, so a frame is one CUDA graph. The equations are in :mod:`warp_sph.kernels.dfsph`.
"""

import math

import numpy as np
import warp as wp

from warp_sph.cells import CellList, device_kind
from warp_sph.kernels import corrections as kcorr
from warp_sph.kernels import dfsph as kd
from warp_sph.kernels import dfsph_solver as kds
from warp_sph.kernels import neighbours as kn
from warp_sph.schemes.base import Scheme
from warp_sph.schemes.wcsph import Sorted, launch_shift
from warp_sph.smoothing import kernel_values
from warp_sph.state import State

# Fewest velocity corrections per step of the density solver (Bender & Koschier 2017) and of the divergence
# solver (SPlisHSPlasH's default).
DENSITY_MIN_ITERATIONS = 2
DIVERGENCE_MIN_ITERATIONS = 1
# A wall particle's Jacobi diagonal is at least this fraction of a fluid particle's in a full lattice
# (kernels.dfsph: a wall particle barely reached by fluid would otherwise take a huge step).
WALL_COUPLING = 0.5
# The same floor for a fluid particle's diagonal, smaller (a particle at a free surface keeps its own): without
# it a 3D droplet meeting another was thrown at 130 m/s. On the still tank (H/20) the deepest probe read 2.4 %
# with 0.5, 1.5 % with 0.1 (the probes' noise is about 1 %).
FLUID_COUPLING = 0.1
# Jacobi sweeps k -> k + omega D^-1 (e - A k) converge for omega < 2 / lambda_max(D^-1 A). lambda_max grows with the
# kernel's reach (power iteration on the still tank's lattice, Wendland C2, 2D: 2.6 at h = 1.3 dp, 5.6 at
# h = 2 dp, walls included or not), so the unrelaxed sweep diverges at both; it is estimated for each scene at
# its start and omega takes OMEGA_LIMIT_FRACTION of the limit, for the margin the flow's disorder needs (0.75 of
# it took 17 density iterations per step on the still tank at h = 2 dp against 25 at 0.5, with no other gain).
POWER_ITERATIONS = 40
OMEGA_LIMIT_FRACTION = 0.5
# The sweeps are accelerated by Chebyshev's semi-iteration (kernels.dfsph_solver._step) on the eigenvalues of D^-1 A in
# [upper / CHEBYSHEV_CONDITION, upper], upper = lambda_max / OMEGA_LIMIT_FRACTION (the relaxed sweep's stability
# bound, the same margin; its first sweep is the relaxed sweep's). Eigenvalues below the interval (the smooth
# modes) still fall, more slowly; none grows. 0 turns it off. Why 20: docs/validation.md (DFSPH's constants).
CHEBYSHEV_CONDITION = 20.0
# Fraction of the last step's stiffness each solver starts from. Measured on the still tank (dp = 0.02 m,
# h = 2 dp, 2 s): 1.0 (the full warm start) loses a particle through the floor at 1.37 s; 0.5 leaves an rms
# speed of 0.032 m/s in 28 density iterations per step; 0 the same speed in 48.
WARM_START = 0.5
# No penetration: the closest a fluid particle may come to a wall particle in a step is
# kernels.corrections.contact_distance (CONTACT_FACTOR sqrt(d) dp / 2, WCSPH's wall guard's too). In 2D (0.75 dp): a
# still tank's deepest probe read 1.5 % (9.8 % at 0.9 dp, where the contact carried part of the weight); in 3D
# (0.92 dp) SPHERIC Test 2 lost no particle (at 0.75 dp a splash sank through the hollows).
# The most density excess one step corrects, as a fraction of rho0 (kernels.dfsph).
ERROR_CAP = 0.01
# The divergence solver leaves alone particles below this fraction of rho0 (kernels.dfsph).
DIVERGENCE_FLOOR = 0.9
# Neighbour lists (kernels.neighbours.RECORD_NEIGHBOURS, listed_kernel): a step passes over the same neighbours
# about 16 times, so on these devices it records them once per step and each pass then visits its pairs alone
# instead of every candidate of the cells around (in 3D at h = 1.3 dp, 2 cells per support, about 3.7 candidates
# a neighbour). The list holds LIST_SLACK x a full lattice's neighbours and is built wider when a step's most
# crowded particle overflows it (a slot costs 16 B, about 1.8 kB a particle in 3D). Lists pay on the CPU and
# the GPU alike: docs/validation.md (DFSPH's constants).
LIST_DEVICES = ("cpu", "cuda")
LIST_SLACK = 1.5
# With particle shifting, dt is also at most SHIFT_STRAIN / max |S| (S: the strain rate, symmetric part of
# grad v): a step may shear the lattice by this much at most. A shift pass per step can undo only so much
# disorder (a larger shift per step collapses it: 2x and 2.5x did on Taylor-Green), so the flow's shear per step
# must stay below what one pass undoes. Why 0.02: docs/validation.md (DFSPH's constants).
SHIFT_STRAIN = 0.02


def _lattice_radii(model, kernel) -> np.ndarray:
    """Distances [m] from one particle of the fluid's lattice (cell volume m / rho0) to the others within the
    support, itself included."""
    d = model.dimensions
    s = (model.mass / model.rho0) ** (1.0 / d)
    reach = int(np.ceil(kernel.support / s)) + 1
    axes = [np.arange(-reach, reach + 1)] * d
    offsets = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, d) * s
    r = np.linalg.norm(offsets, axis=1)
    return r[r < kernel.support]


def lattice_density(model, kernel, device) -> float:
    """sum_k m W(|x_k|) over the fluid's lattice [kg/m^3]."""
    return float(model.mass * np.sum(kernel_values(kernel, _lattice_radii(model, kernel), device), dtype=np.float64))


def lattice_coupling(model, consts, device) -> float:
    """sum_k |m grad W(x_k)|^2 over the fluid's lattice [kg^2/m^8], with the solver's mass (dW/dr by central
    differences of W)."""
    kernel = consts.kernel
    r = _lattice_radii(model, kernel)
    r = r[r > 0.0]
    eps = 1.0e-4 * kernel.h
    dw = (kernel_values(kernel, r + eps, device) - kernel_values(kernel, r - eps, device)) / (2.0 * eps)
    return float(np.sum((consts.mass * dw) ** 2, dtype=np.float64))


class Dfsph(Scheme):
    """Divergence-free SPH with the project's wall particles as pressure boundaries; see the module docstring
    and :class:`~warp_sph.schemes.base.Scheme`.

    Attributes:
        lambda_max: The solvers' largest eigenvalue (Jacobi-scaled) at the start of the run (``prepare``).
        last: The last step's iterations and mean errors per solver (read from the device).
        totals: Counters since :meth:`reset_totals` (the start): steps, density and divergence iterations, the
            density solver's mean error (summed on the device, ``kernels.dfsph.tally_step``), host reads of the
            solvers' flags.
        dt_step, step_count: (1,) the step [s] the passes read and the steps taken, on the device (the host loop
            fills them; the device clock writes them: ``warp_sph.clock``).
        step_taken: (1,) int: 0 where a step on the device clock found its neighbour list overflowed and did
            nothing (the clock then stops, :meth:`resize_for_step` builds the list wider, and the step is taken
            again).
        arrays_version: Counts the step's arrays replaced (the neighbour list grown), so that the device clock
            captures its graph again.
    """

    weakly_compressible = False

    def __init__(self, model, scene, device, capacity=None, bounds=None, align=None):
        super().__init__(model, scene, device, capacity, bounds, align)
        cfg = scene.solver
        self.cfl = float(cfg.cfl)
        # The summation density of the fluid's own lattice is not exactly rho0 (m = rho0 per lattice cell, and the
        # sum m W over a lattice differs from the integral of W: +0.12 % for Wendland C2 at h = 2 dp in 2D); the
        # solver would expand the still lattice by that much in its first step. The mass it sums with is scaled
        # so the lattice reads rho0 (as SPlisHSPlasH's lattice volume factor does).
        self.lattice_density = lattice_density(model, self.consts.kernel, self.device)
        self.consts.mass = float(model.mass * model.rho0 / self.lattice_density)
        self.dt_max = float(cfg.dt_max)
        self.tolerance = (float(cfg.density_tolerance), float(cfg.divergence_tolerance))
        self.max_iterations = int(cfg.max_iterations)
        self.divergence = bool(cfg.divergence_solver)
        nu = float(scene.material.viscosity)
        self.xsph = float(cfg.xsph)
        self.viscous_dt = 0.125 * model.half_support**2 / nu if nu > 0.0 else math.inf
        self.forces_pass = kd.forces_pass(nu > 0.0, self.xsph > 0.0)
        # Particle shifting (the WCSPH scheme's pass, kernels.corrections.SHIFT): it moves a particle by
        # -A h c0 dt grad C; with no sound speed here, c0 dt is WCSPH's acoustic step's, cfl h, so that the shift
        # per step is the same (DFSPH's steps are longer: it shifts less per second).
        self.shifting = float(cfg.shifting) > 0.0
        self._strain_over_cfl = SHIFT_STRAIN / self.cfl if self.shifting else 0.0  # kernels.dfsph.step_bound
        if self.shifting:
            self.consts.w_dp = float(kernel_values(self.consts.kernel, [model.dp], self.device)[0])
            self.consts.c0 = 1.0
            self._shift_in = kcorr.ShiftInputs()
            self._shift_in.dt = wp.full(1, self.cfl * model.half_support, dtype=float, device=self.device)
            self._shift_in.mode = kcorr.SHIFT_AND_STRAIN
            self._shift_out = kcorr.ShiftOutputs()
            self._shift_out.strain2 = wp.zeros(1, dtype=float, device=self.device)
        d, n, dev = model.dimensions, self.n, self.device
        period = model.period if model.period is not None else np.zeros(3)
        self.cells = CellList(*self.bounds, model.support, n, d, dev, period=period, align=self.align)
        self.sorted = Sorted(n, dev)
        # The step on the device: its dt, the steps taken, the next step's bound (kernels.dfsph.step_bound) and
        # whether a step on the device clock was taken; each solve's loop condition.
        self.dt_step = wp.zeros(1, dtype=float, device=dev)
        self.step_count = wp.zeros(1, dtype=int, device=dev)
        self._dt_bound = wp.full(1, 1.0e30, dtype=float, device=dev)
        self.step_taken = wp.ones(1, dtype=int, device=dev)
        self._go = wp.zeros(1, dtype=int, device=dev)
        self.arrays_version = 0
        self.reach = wp.zeros(1, dtype=float, device=dev)  # records are evaluated where they were binned
        self.listed = device_kind(dev) in LIST_DEVICES
        if self.listed:
            self._list_in = kn.ListInputs()
            self._list_in.radius = float(self.consts.kernel.support)
            lattice = len(_lattice_radii(model, self.consts.kernel))
            self.neighbours = self._new_list(int(math.ceil(LIST_SLACK * lattice)))
        # Per particle, cell order: density, factor, the two velocities of a step (after
        # the divergence solver; after the non-pressure forces and the density solver), the current stiffness
        # and the stiffness applied so far per solver (row 0 density, row 1 divergence).
        self.rho = wp.zeros(n, dtype=float, device=dev)
        self.alpha = wp.zeros(n, dtype=float, device=dev)
        self.vel = wp.zeros(n, dtype=wp.vec3, device=dev)
        self.vel_star = wp.zeros(n, dtype=wp.vec3, device=dev)
        self.kappa = wp.zeros(n, dtype=float, device=dev)
        self.kappa_sum = wp.zeros((2, n), dtype=float, device=dev)
        # By particle id, over steps: the last step's stiffness sums (the warm start, the pressure output).
        self.kappa_by_id = wp.zeros((2, model.n), dtype=float, device=dev)
        if model.p_hydrostatic is not None:
            # The first step warm-starts from the still water's pressure (p = rho^2 k), as if a step before it had
            # solved it. A deep column starting from no pressure took its first steps at the 100-iteration cap.
            # Measured, density iterations of the first steps: the 2D dam break at a/80 100 six times, then 6 ->
            # 100, 11, then 2; at a/40 100, 100, 100, 2 -> 100, 27, 2, 2; the still tank at H/20 4, 26, 9 -> 2, 15,
            # 20. The dam break's first step stays at the cap: its column's face starts at the hydrostatic
            # pressure, which the face's release takes away. Starting from all of it (not WARM_START's half) gave
            # the dam breaks 100, 8 and 100, 12, but the still tank's deepest probe 4.6 % (bound 4 %).
            start = np.zeros((2, model.n), dtype=np.float32)
            start[kd.DENSITY_SOLVER] = model.p_hydrostatic / np.float32(model.rho0**2)
            self.kappa_by_id.assign(start)
        self.wall_rho_by_id = wp.zeros(model.n, dtype=float, device=dev)
        self.wall_rho = wp.zeros(n, dtype=float, device=dev)
        self._pressure = wp.zeros(n, dtype=float, device=dev)
        # Device-side solver state: done flags, corrections taken, last mean error, the error sum.
        self.done = wp.zeros(2, dtype=int, device=dev)
        self._never = wp.zeros(2, dtype=int, device=dev)
        self.iterations = wp.zeros(2, dtype=int, device=dev)
        self.error = wp.zeros(2, dtype=float, device=dev)
        self.error_sum = wp.zeros(int(kd.ERROR_SLOTS), dtype=wp.int64, device=dev)
        self.speed2 = wp.zeros(1, dtype=float, device=dev)
        self._in = kd.DfsphInputs()
        self._in.rho, self._in.alpha, self._in.kappa = self.rho, self.alpha, self.kappa
        self._in.done = self.done
        self._in.wall_rho = self.wall_rho
        coupling = lattice_coupling(model, self.consts, dev)
        self._in.wall_coupling = WALL_COUPLING * coupling
        self._in.fluid_coupling = FLUID_COUPLING * coupling
        self._in.omega = 1.0
        self._in.chebyshev = 0
        self._in.cheb_theta, self._in.cheb_delta, self._in.cheb_mu = 1.0, 0.5, 1.0
        self._in.iterations = self.iterations
        self._in.dt = self.dt_step
        self.lambda_max = 1.0
        self._in.accumulate = 1
        # Every axis periodic: no free surface can form (kernels.dfsph: no projection, error from the mean).
        self.enclosed = bool(np.all(np.asarray(period)[:d] > 0.0))
        self._in.enclosed = int(self.enclosed)
        self.rho_sum = wp.zeros(1, dtype=wp.int64, device=dev)
        self._in.rho_sum = self.rho_sum
        self._in.n_fluid = float(model.n_fluid)
        self._in.contact = kcorr.contact_distance(model.dimensions, model.dp)
        self._in.error_cap = ERROR_CAP * model.rho0
        self._in.divergence_floor = DIVERGENCE_FLOOR * model.rho0
        self._out = kd.DfsphOutputs()
        self._out.rho, self._out.alpha, self._out.kappa = self.rho, self.alpha, self.kappa
        self._out.error_sum = self.error_sum
        self._out.force = wp.zeros(1, dtype=wp.vec3, device=dev)  # the force probes' array, on their first use
        self.tally = wp.zeros(3, dtype=wp.float64, device=dev)  # kernels.dfsph.tally_step
        self._tally_from = 0
        self.flag_reads = 0
        self._n_fluid_active = float(model.n_fluid)

    # --- the Scheme interface ---------------------------------------------------------------------------
    def new_state(self) -> State:
        return State(self.n, self.device)

    @property
    def nbytes(self) -> int:
        """Device memory of the scratch (records, per-particle solver arrays, by-id arrays, cell list) [bytes]."""
        n, n_model = self.n, self.model.n
        listed = self.neighbours.width * n * (4 + 12) + n * 4 if self.listed else 0
        return self.sorted.nbytes + n * (4 * 5 + 12 * 2 + 4) + n_model * 12 + self.cells.nbytes + listed

    def set_active(self, n_active: int):
        super().set_active(n_active)
        self.cells.n_active = self.n_active
        self._n_fluid_active = float(self.n_fluid - (self.n - self.n_active))
        self._in.n_fluid = self._n_fluid_active

    def prepare(self, state: State):
        self.sort(state)  # both read the records of state's positions
        self.wall_densities()
        self.lambda_max = self.spectral_radius()
        self._in.omega = OMEGA_LIMIT_FRACTION * 2.0 / self.lambda_max
        if CHEBYSHEV_CONDITION > 1.0:  # Chebyshev's steps on [upper / condition, upper], upper Jacobi's limit
            upper = self.lambda_max / OMEGA_LIMIT_FRACTION
            lower = upper / CHEBYSHEV_CONDITION
            self._in.chebyshev = 1
            self._in.cheb_theta, self._in.cheb_delta = 0.5 * (upper + lower), 0.5 * (upper - lower)
            self._in.cheb_mu = math.acosh(self._in.cheb_theta / self._in.cheb_delta)
        speed2 = np.max(np.sum(state.v.numpy()[: self.n_active] ** 2, axis=1), initial=0.0)
        self.speed2.fill_(float(speed2))
        if self.shifting:  # the first step's strain rate, from the records just sorted (nothing moves)
            self._shift_in.mode = kcorr.SHIFT_STRAIN_ONLY
            self._shift(state)
            self._shift_in.mode = kcorr.SHIFT_AND_STRAIN
        self._bound()

    def stable_dt(self) -> float:
        """dt = min(cfl dp / max |v|, dt_max, 0.125 h^2 / nu) [s], from the last step's velocities; with particle
        shifting also at most SHIFT_STRAIN / max |S| (the strain rate at the last step's start). The same float64
        expression as the device clock's (``kernels.clock.clock_end``) on the same float32 bound; NaN after a
        blow-up."""
        bound = float(self._dt_bound.numpy()[0])
        if not math.isfinite(bound):
            return math.nan
        return min(self.cfl * bound, self.viscous_dt, self.dt_max)

    def _bound(self):
        """The next step's bound from this step's fastest speed (and strain rate), on the device."""
        strain2 = self._shift_out.strain2 if self.shifting else self.speed2  # unread without shifting
        wp.launch(
            kd.step_bound,
            1,
            inputs=[self.speed2, strain2, float(self.model.dp), self._strain_over_cfl],
            outputs=[self._dt_bound],
            device=self.device,
        )

    @property
    def last(self) -> dict:
        it, err = self.iterations.numpy(), self.error.numpy()
        return {
            "iterations": int(it[0]),
            "divergence_iterations": int(it[1]),
            "density_error": float(err[0]),
            "divergence_error": float(err[1]),
        }

    @property
    def totals(self) -> dict:
        tally = self.tally.numpy()
        return {
            "steps": self.steps_taken - self._tally_from,
            "iterations": int(round(tally[0])),
            "divergence_iterations": int(round(tally[1])),
            "density_error": float(tally[2]),
            "flag_reads": self.flag_reads,
        }

    def reset_totals(self):
        """Counts :attr:`totals` from now (a benchmark's timed steps)."""
        self.tally.zero_()
        self._tally_from = self.steps_taken
        self.flag_reads = 0

    def stats(self) -> dict:
        """The last step's iterations and mean errors (relative to rho0), and the run's means per step (the progress
        line and run.json show them)."""
        totals = self.totals
        steps = max(totals["steps"], 1)
        return {
            **self.last,
            "mean_iterations": totals["iterations"] / steps,
            "mean_divergence_iterations": totals["divergence_iterations"] / steps,
            "mean_density_error": totals["density_error"] / steps,
        }

    def boundary_forces(self, state: State) -> np.ndarray:
        """The pressure force [N] (per metre in 2D) the fluid exerts on each boundary particle, (n_boundary, 3)
        by id - n_fluid: the reaction to the velocity correction's fluid-wall pair terms, with the stiffness of
        the last step's two solves (p = rho^2 sum k), on ``state`` (a diagnostic for force probes; the next step
        sorts again and rebuilds what this overwrites)."""
        if len(self._out.force) != self.n:
            self._out.force = wp.zeros(self.n, dtype=wp.vec3, device=self.device)
        self.sort(state)
        self._gather(1.0)
        wp.launch(kd.sum_solvers, self.n_active, inputs=[self.kappa_sum], outputs=[self.kappa], device=self.device)
        self._in.kappa = self.kappa
        self._out.force.zero_()
        self._launch(kd.WALL_FORCE)
        out = self.by_boundary_id(self.sorted.ids, self._out.force)
        self.kappa.zero_()
        return out

    def solver_state(self) -> dict:
        """The last step's stiffness sums by id (both solvers' warm start), the fastest speed and, with shifting,
        the largest strain rate (both set the next dt)."""
        out = {"dfsph_kappa": self.kappa_by_id.numpy().copy(), "dfsph_speed2": self.speed2.numpy().copy()}
        if self.shifting:
            out["dfsph_strain2"] = self._shift_out.strain2.numpy().copy()
        return out

    def restore_solver_state(self, arrays: dict) -> None:
        if "dfsph_kappa" in arrays:
            self.kappa_by_id.assign(arrays["dfsph_kappa"])
            self.speed2.assign(arrays["dfsph_speed2"])
        if self.shifting and "dfsph_strain2" in arrays:
            self._shift_out.strain2.assign(arrays["dfsph_strain2"])
        self._bound()

    def pressure_of(self, state: State) -> np.ndarray:
        """p_i = rho_i^2 (sum of both solvers' stiffness over the last step) [Pa], (n_active,) in state order."""
        return self.pressure_array(state, self.n_active).numpy()[: self.n_active].copy()

    def pressure_array(self, state: State, n: int) -> wp.array:
        """:meth:`pressure_of` of particles ``[0, n)`` as a device array (valid until the next call)."""
        wp.launch(
            kd.pressure_by_id,
            n,
            inputs=[state.rho, state.ids, self.kappa_by_id],
            outputs=[self._pressure],
            device=self.device,
        )
        return self._pressure

    # --- the step ------------------------------------------------------------------------------------------
    def step(self, state_in: State, state_out: State, dt: float | None):
        """Advances ``state_in`` by ``dt`` [s] into ``state_out`` (cell order; may be ``state_in``).

        With ``dt`` None the step reads its dt from :attr:`dt_step`, which the device clock sets, and runs each
        solve as a device loop (``wp.capture_while`` on the solver's convergence): no host value enters it and the
        host reads nothing, so the step can be captured in a CUDA graph. Its neighbour list cannot grow there: a
        step whose list overflows does nothing but clear :attr:`step_taken`."""
        on_clock = dt is None
        if not on_clock:
            self.dt_step.fill_(float(dt))
        with self.timer("neighbours"):
            self.sort(state_in, on_clock)
        if on_clock and self.listed:
            wp.capture_if(self.step_taken, self._advance, on_clock=True, state_out=state_out)
        else:
            self._advance(on_clock, state_out)
        if not on_clock:
            self.steps_taken += 1

    def _advance(self, on_clock: bool, state_out: State):
        """The step after the neighbours (:meth:`step`)."""
        with self.timer("neighbours"):
            self._gather(WARM_START)
        with self.timer("density"):
            self.rho_sum.zero_()
            self._launch(kd.FACTOR)
        self.done.zero_()
        self.iterations.zero_()
        if self.divergence:
            with self.timer("divergence"):
                self.solve(kd.DIVERGENCE_SOLVER, self.vel, 0.0, DIVERGENCE_MIN_ITERATIONS, on_clock)
        with self.timer("forces"):
            self._in.vel, self._out.vel = self.vel, self.vel_star
            self._in.density_weight = self.xsph
            self._launch(self.forces_pass)
        with self.timer("pressure"):
            self.solve(kd.DENSITY_SOLVER, self.vel_star, 1.0, DENSITY_MIN_ITERATIONS, on_clock)
        with self.timer("contact"):
            self._in.vel, self._out.vel = self.vel_star, self.vel_star
            self._launch(kd.CONTACT)
        with self.timer("integrate"):
            self.speed2.zero_()
            wp.launch(
                kd.finish_step,
                self.n_active,
                inputs=[
                    self.consts,
                    self.sorted.rec,
                    self.sorted.ids,
                    self.vel_star,
                    self.rho,
                    self.kappa_sum,
                    self.dt_step,
                ],
                outputs=[state_out.x, state_out.v, state_out.rho, state_out.ids, self.kappa_by_id, self.speed2],
                device=self.device,
            )
        if self.shifting:
            with self.timer("shift"):
                self._shift(state_out)
        self._bound()
        wp.launch(kd.tally_step, 1, inputs=[self.iterations, self.error], outputs=[self.tally], device=self.device)

    # --- stages ------------------------------------------------------------------------------------------------
    def _launch(self, spec):
        if self.listed:
            kn.launch_listed(
                spec, self.cells, self.neighbours, self.consts, self.sorted.rec, self._in, self._out, self.device
            )
        else:
            kn.launch(spec, self.cells, self.reach, self.consts, self.sorted.rec, self._in, self._out, self.device)

    def _shift(self, state: State):
        """Particle shifting of ``state`` (cell order) from the sorted records, recording the largest strain rate
        for the next dt (or only recording it, in SHIFT_STRAIN_ONLY mode)."""
        self._shift_out.strain2.zero_()
        launch_shift(self, self.reach, state)

    def _gather(self, warm: float):
        """Velocities, walls' own density and ``warm`` times the last step's stiffness sums, in the sorted records'
        cell order (``kernels.dfsph.start_step``)."""
        wp.launch(
            kd.start_step,
            self.n_active,
            inputs=[self.sorted.rec, self.sorted.ids, self.kappa_by_id, self.wall_rho_by_id, warm],
            outputs=[self.vel, self.kappa_sum, self.wall_rho],
            device=self.device,
        )

    def sort(self, state: State, on_clock: bool = False):
        """Neighbours: bins ``state`` by cell and gathers it into the sorted, packed records (and, on the list
        devices, records each particle's neighbours; ``on_clock``: without growing the list, see :meth:`step`)."""
        self.sorted.sort(self.cells, self.consts, state, self.device)
        if self.listed:
            self._record_neighbours(on_clock)

    def _new_list(self, width: int) -> kn.NeighbourList:
        nb = kn.NeighbourList()
        nb.count = wp.zeros(self.n, dtype=int, device=self.device)
        nb.index = wp.zeros(self.n * width, dtype=int, device=self.device)
        nb.g = wp.zeros(self.n * width, dtype=wp.vec3, device=self.device)
        nb.most = wp.zeros(1, dtype=int, device=self.device)
        nb.width = width
        nb.stride_i, nb.stride_k = kn.list_strides(self.device, self.n, width)
        return nb

    def _record_neighbours(self, on_clock: bool = False):
        """The neighbour list of the sorted records; rebuilt wider (:meth:`resize_for_step`) when a particle has
        more neighbours than it holds. ``on_clock``: not rebuilt, :attr:`step_taken` says whether it fitted."""
        while True:
            nb = self.neighbours
            nb.most.zero_()
            kn.launch(
                kn.RECORD_NEIGHBOURS,
                self.cells,
                self.reach,
                self.consts,
                self.sorted.rec,
                self._list_in,
                nb,
                self.device,
            )
            if on_clock:
                wp.launch(kn.list_fits, 1, inputs=[nb.most, nb.width], outputs=[self.step_taken], device=self.device)
                return
            if not self.resize_for_step():
                return

    def resize_for_step(self) -> bool:
        """Builds the neighbour list wider (LIST_SLACK x the most crowded particle's count of the last recording)
        if that overflowed it; returns whether it did. The device clock calls it after a step it could not take."""
        most = int(self.neighbours.most.numpy()[0])
        if most <= self.neighbours.width:
            return False
        self.neighbours = self._new_list(max(most, int(math.ceil(LIST_SLACK * most))))
        self.arrays_version += 1  # a captured step holds the old list (warp_sph.clock)
        return True

    def spectral_radius(self) -> float:
        """lambda_max(D^-1 A) of the solvers' linear system at the sorted records' positions (after
        :meth:`wall_densities`), by power iteration: A k is the error that a velocity correction by k causes (the
        velocity pass from rest, then the error pass without the projection), D its diagonal (the factor)."""
        self._gather(0.0)
        self.dt_step.fill_(1.0)  # A scales with dt^2 and D^-1 with 1 / dt^2: any dt
        self._launch(kd.FACTOR)
        alpha = self.alpha.numpy()[: self.n_active]
        moves = (alpha > 0.0).astype(np.float32)
        rng = np.random.default_rng(0)  # a fixed start: the same estimate on every run of a scene
        k = rng.standard_normal(self.n).astype(np.float32)
        k[: self.n_active] *= moves
        k[self.n_active :] = 0.0
        unbounded = np.full((2, self.n), 1.0e30, dtype=np.float32)
        self._in.solver, self._in.density_weight, self._in.done, self._in.omega = 0, 0.0, self._never, 1.0
        self._in.chebyshev = 0
        self._in.divergence_floor = 0.0  # the density solver's operator: every row
        self._out.kappa_sum = self.kappa_sum[0]
        estimate = 0.0
        for _ in range(POWER_ITERATIONS):
            norm = float(np.linalg.norm(k))
            if norm == 0.0:
                break  # nothing can move
            k /= norm
            self.kappa.assign(k)
            self.vel.zero_()
            self._in.vel, self._out.vel, self._in.kappa, self._in.accumulate = self.vel, self.vel, self.kappa, 0
            self._launch(kds.CORRECT)
            self.kappa_sum.assign(unbounded)
            self._launch(kds.ERROR)
            k_next = -self.kappa.numpy()
            k_next[: self.n_active] *= moves
            k_next[self.n_active :] = 0.0
            estimate = float(np.dot(k_next, k))
            k = k_next
        self.kappa.zero_()
        self.kappa_sum.zero_()
        self.vel.zero_()
        self._in.done = self.done
        self._in.divergence_floor = DIVERGENCE_FLOOR * self.model.rho0
        return max(estimate, 1.0)

    def wall_densities(self):
        """Each wall particle's density from the wall particles around it, at the sorted records' positions, by id
        (walls keep their shape, so once; bodies moving past each other change it only where they meet)."""
        w_in, w_out = kd.WallDensityInputs(), kd.WallDensityOutputs()
        w_in.ids, w_out.wall_rho_by_id = self.sorted.ids, self.wall_rho_by_id
        kn.launch(kd.WALL_DENSITY, self.cells, self.reach, self.consts, self.sorted.rec, w_in, w_out, self.device)

    def solve(self, solver: int, vel: wp.array, density_weight: float, min_iterations: int, on_clock: bool = False):
        """One of the two pressure solvers on ``vel`` (in place): the warm start (WARM_START times the last step's
        stiffness of each particle), then Jacobi sweeps until the device's done flag is set: read by the host after
        each batch of sweeps, or (``on_clock``) the condition of a device loop, which the host never reads."""
        tolerance = self.tolerance[solver]
        kappa_sum = self.kappa_sum[solver]
        self._in.vel, self._out.vel = vel, vel
        self._in.solver, self._in.density_weight = solver, density_weight
        self._out.kappa_sum = kappa_sum
        # Warm start: applied once, without a done flag and without adding it again.
        self._in.done = self._never
        self._in.kappa, self._in.accumulate = kappa_sum, 0
        self._launch(kds.CORRECT)
        self._in.kappa, self._in.accumulate, self._in.done = self.kappa, 1, self.done
        self.error_sum.zero_()
        if on_clock:
            self._go.fill_(1)
            wp.capture_while(self._go, self._sweep, solver=solver, tolerance=tolerance, min_iterations=min_iterations)
            return
        sweeps, batch, limit = 0, min_iterations + 1, self.max_iterations + 1
        while sweeps < limit:
            for _ in range(min(batch, limit - sweeps)):
                self._sweep(solver, tolerance, min_iterations)
                sweeps += 1
            self.flag_reads += 1
            if self.done.numpy()[solver]:
                break
            batch = 2 if sweeps == min_iterations + 1 else batch * 2

    def _sweep(self, solver: int, tolerance: float, min_iterations: int):
        """One sweep of ``solver``: the error pass, the convergence test (which sets the done flag and clears the
        device loop's condition), the velocity correction."""
        self._launch(kds.ERROR)
        wp.launch(
            kd.converge,
            1,
            inputs=[
                solver,
                self._n_fluid_active,
                float(self.model.rho0),
                tolerance,
                min_iterations,
                self.max_iterations,
            ],
            outputs=[self.error_sum, self.iterations, self.error, self.done, self._go],
            device=self.device,
        )
        self._launch(kds.CORRECT)
