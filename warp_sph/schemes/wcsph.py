"""Weakly-compressible SPH (``solver.scheme: wcsph``): one step is the pipeline

    neighbours (sort by cell, pack records) -> density (summation, optional) -> walls (Adami or mDBC, optional)
    -> rates (continuity, momentum, stable dt) -> integrate (symplectic or Verlet) -> shift (optional)

All scratch memory is allocated in the constructor; :meth:`Wcsph.step` only launches kernels. The equations
are in :mod:`warp_sph.kernels.wcsph`.
"""

import math

import numpy as np
import warp as wp

from warp_sph.cells import CellList, view
from warp_sph.kernels import constants as kc
from warp_sph.kernels import corrections as kcorr
from warp_sph.kernels import neighbours as kn
from warp_sph.kernels import wcsph as kw
from warp_sph.model import scheme_options
from warp_sph.schemes.base import Scheme
from warp_sph.smoothing import kernel_values
from warp_sph.state import State

# Verlet: a first-order step every this many steps keeps the two interleaved solutions together
# (DualSPHysics' VerletSteps default).
VERLET_EULER_EVERY = 40


class Sorted:
    """Cell-ordered particles: the packed records the neighbour loop reads and the original ids.

    The Verlet history is not kept here: for the one step that needs it in cell order, it is gathered into
    the output state's ``x`` and ``rho`` (see :meth:`Wcsph.step`), which hold nothing until the integration
    writes them, element by element, after reading the history at the same index.

    Attributes:
        rec: :class:`~warp_sph.kernels.constants.Records` (x_rho, v_p), (n,) vec4 each.
        ids: (n,) int original particle index, or None (the half-step records share the sorted ids).
    """

    def __init__(self, n: int, device, ids: bool = True):
        self.rec = kc.Records()
        self.rec.x_rho = wp.zeros(n, dtype=wp.vec4, device=device)
        self.rec.v_p = wp.zeros(n, dtype=wp.vec4, device=device)
        self.ids = wp.zeros(n, dtype=int, device=device) if ids else None

    @property
    def nbytes(self) -> int:
        n = self.rec.x_rho.shape[0]
        return n * (32 + (4 if self.ids is not None else 0))

    def sort(self, cells: CellList, consts, state: State, device):
        """Bins ``state``'s first ``cells.n_active`` particles by cell and gathers them into these records (the
        neighbours stage of every scheme)."""
        cells.build(state.x, state.ids, consts.n_fluid)
        wp.launch(
            kn.gather_records,
            cells.n_active,
            inputs=[cells.perm, consts, state.x, state.v, state.rho, state.ids],
            outputs=[self.rec.x_rho, self.rec.v_p, self.ids],
            device=device,
        )


class Symplectic:
    """Symplectic predictor-corrector (DualSPHysics): two rates passes per step, the second at t + dt/2 on the
    cell list of t (searched farther by the largest half-step displacement)."""

    needs_history = False

    def __init__(self, scheme: "Wcsph"):
        self.s = scheme
        self.mid = Sorted(scheme.n, scheme.device, ids=False)

    def advance(self, state_out: State):
        s, mid, srt = self.s, self.mid, self.s.sorted
        with s.timer("integrate"):
            wp.launch(
                kw.predict_half_step,
                s.n_active,
                inputs=[s.consts, srt.rec.x_rho, srt.rec.v_p, s.dvdt, s.drhodt, s.dt_step],
                outputs=[mid.rec.x_rho, mid.rec.v_p, s.reach],
                device=s.device,
            )
        if s.halfway is not None:  # a decomposed run: halo copies' half-step records from their owners
            s.halfway(mid.rec, srt.ids)
        with s.timer("forces"):
            s.rates(mid.rec, 1)
        with s.timer("integrate"):
            wp.launch(
                kw.correct_full_step,
                s.n_active,
                inputs=[s.consts, srt.rec.x_rho, srt.rec.v_p, srt.ids, mid.rec.x_rho, s.dvdt, s.drhodt, s.dt_step],
                outputs=[state_out.x, state_out.v, state_out.rho, state_out.ids],
                device=s.device,
            )


class Verlet:
    """Verlet (DualSPHysics): one rates pass per step, a first-order step every VERLET_EULER_EVERY."""

    needs_history = True

    def __init__(self, scheme: "Wcsph"):
        self.s = scheme
        self.mid = None

    def advance(self, state_out: State):
        s, srt = self.s, self.s.sorted
        with s.timer("integrate"):
            wp.launch(
                kw.verlet_step,
                s.n_active,
                inputs=[
                    s.consts,
                    srt.rec.x_rho,
                    srt.rec.v_p,
                    srt.ids,
                    state_out.x,  # v^{n-1} in cell order (Wcsph.step), read before x^{n+1} overwrites it
                    state_out.rho,  # rho^{n-1} likewise
                    s.dvdt,
                    s.drhodt,
                    s.dt_step,
                    s.step_count,
                    VERLET_EULER_EVERY,
                ],
                outputs=[state_out.x, state_out.v, state_out.rho, state_out.ids, state_out.v_prev, state_out.rho_prev],
                device=s.device,
            )


INTEGRATORS = {"symplectic": Symplectic, "verlet": Verlet}


def launch_shift(scheme, reach: wp.array, state_out: State):
    """Particle shifting (``kernels.corrections.SHIFT``) of ``state_out`` (cell order) from the records of the
    step's start, with ``scheme``'s cell list, constants and shift structs (WCSPH and DFSPH alike)."""
    scheme._shift_out.x, scheme._shift_out.v = state_out.x, state_out.v
    kn.launch(
        kcorr.SHIFT,
        scheme.cells,
        reach,
        scheme.consts,
        scheme.sorted.rec,
        scheme._shift_in,
        scheme._shift_out,
        scheme.device,
    )


class Wcsph(Scheme):
    """Weakly-compressible SPH with dynamic, Adami or mDBC wall particles; symplectic or Verlet time integration;
    optional summation density and particle shifting. See :class:`~warp_sph.schemes.base.Scheme`."""

    def __init__(self, model, scene, device, capacity=None, bounds=None, align=None):
        super().__init__(model, scene, device, capacity, bounds, align)
        cfg = scene.solver
        diffusion, viscosity, wall = scheme_options(cfg)
        # The GPU compiles the kernel's shape into the rates pass (7 % of the pass); the CPU keeps one variant.
        shape = int(self.consts.kernel.shape) if self.device.is_cuda else None
        self.rates_pass = kw.rates_pass(diffusion, viscosity, wall, shape)
        self.wall_force_pass = kw.wall_force_pass(viscosity, wall)  # built here, compiled on first use
        self.adami = wall == kc.WALL_ADAMI
        self.mdbc = wall == kc.WALL_MDBC
        self.shifting = cfg.shifting > 0.0
        self.summation = cfg.density_model == "summation"
        if self.shifting:  # W(dp), by the device functions the shifting pass evaluates
            self.consts.w_dp = float(kernel_values(self.consts.kernel, [model.dp], self.device)[0])
        self.cfl = float(cfg.cfl)
        nu = scene.material.viscosity
        laminar = viscosity == kc.VISCOSITY_LAMINAR and nu > 0.0
        self.viscous_dt = 0.125 * model.half_support**2 / nu if laminar else math.inf
        d, n, dev = model.dimensions, self.n, self.device
        # The grid spans every place a particle can reach (the domain, the walls, the walls' motion).
        period = model.period if model.period is not None else np.zeros(3)
        self.cells = CellList(*self.bounds, model.support, n, d, dev, period=period, align=self.align)
        self.integrator = INTEGRATORS[cfg.integrator](self)
        self.sorted = Sorted(n, dev)
        # The rates live one step, from the rates pass that follows the sort to the integration: they borrow the
        # cell list's sort buffer (16 bytes per particle, free once the gather has read the permutation).
        self.dvdt = self.cells.scratch(wp.vec3, n)
        self.drhodt = self.cells.scratch(float, n, offset=12 * n)
        self.reach = wp.zeros(1, dtype=float, device=dev)  # how far records moved since they were binned
        self._no_reach = wp.zeros(1, dtype=float, device=dev)
        self._dt_bound = wp.full(1, 1.0e30, dtype=float, device=dev)
        # The step's dt [s] and the steps taken before it, as the integration kernels read them: written by
        # the host each step, or by the device clock of a captured run (warp_sph.clock).
        self.dt_step = wp.zeros(1, dtype=float, device=dev)
        self.step_count = wp.zeros(1, dtype=int, device=dev)
        # Adami walls' fictitious no-slip velocities, in cell order (one unused entry for other walls).
        self.wall_velocity = wp.zeros(n if self.adami or self.mdbc else 1, dtype=wp.vec3, device=dev)
        self._rates_in = kw.RatesInputs()
        self._rates_in.wall_velocity = self.wall_velocity
        # Per rates evaluation of a step (symplectic: t, t + dt/2), where rates are needed along own_axis.
        self.needed = [(-1.0e30, 1.0e30)] * 2
        self._rates_out = kw.RatesOutputs()
        self._rates_out.dvdt, self._rates_out.drhodt, self._rates_out.dt = self.dvdt, self.drhodt, self._dt_bound
        self._density_in = kw.DensityInputs()
        self._density_in.floor = float(model.rho0)
        self._density_out = kw.DensityOutputs()
        self._density_out.rho = self.drhodt  # free until the rates pass that follows: scratch
        self._walls_in = kcorr.WallInputs()
        self._walls_in.body_acceleration = wp.vec3(*(model.gravity + model.body_force).tolist())
        self._walls_in.moving = 0  # walls at rest until attach_motion
        self._walls_in.ids = self.sorted.ids
        none = wp.zeros(1, dtype=wp.vec3, device=dev)
        self._walls_in.body = wp.zeros(1, dtype=int, device=dev)
        self._walls_in.acceleration = self._walls_in.omega = self._walls_in.alpha = self._walls_in.centre = none
        self._walls_in.rotation = wp.zeros(1, dtype=wp.mat33, device=dev)
        ghost = model.ghost if self.mdbc and model.n_boundary > 0 else np.zeros((1, 3), np.float32)
        self._walls_in.ghost = wp.array(ghost, dtype=wp.vec3, device=dev)
        self._walls_in.slip = kcorr.MDBC_SLIP[cfg.mdbc_slip]
        self._walls_out = kcorr.WallOutputs()
        self._walls_out.wall_velocity = self.wall_velocity
        self._shift_in = kcorr.ShiftInputs()
        self._shift_in.dt = self.dt_step
        self._wall_force = None  # allocated on the first force probe sample
        self._shift_in.mode = kcorr.SHIFT_MOVE
        self.guard = bool(cfg.wall_guard)
        self._guard_in = kcorr.GuardInputs()
        self._guard_in.contact = kcorr.contact_distance(d, model.dp)
        self._guard_out = kcorr.GuardOutputs()
        self._shift_out = kcorr.ShiftOutputs()
        self._shift_out.strain2 = wp.zeros(1, dtype=float, device=self.device)  # read by DFSPH only

    def idle_scratch(self, dtype, length: int) -> wp.array:
        """``length`` elements of ``dtype`` (16 n bytes in all) over the sorted records, whose contents matter
        only from one step's gather to its end: free between steps (a decomposed run's exchange uses it)."""
        return view(self.sorted.rec.x_rho, dtype, length)

    def attach_motion(self, motion):
        """Makes the Adami walls' hydrostatic term see the moving walls' own acceleration (``motion``: a
        :class:`warp_sph.motion.Motion`, whose per-body arrays it updates at every placement)."""
        w = self._walls_in
        w.moving = 1
        w.body, w.acceleration, w.omega, w.alpha, w.centre, w.rotation = (
            motion.body,
            motion.acceleration,
            motion.omega,
            motion.alpha,
            motion.centre_now,
            motion.rotation,
        )

    @staticmethod
    def _pass_chain(cfg) -> tuple:
        """``(per_rates, evaluations, resum)`` of a step with solver settings ``cfg``: the passes over
        neighbours each rates evaluation chains (summation density and Adami walls before the rates pass), the
        rates evaluations (symplectic: 2), and 1 when the step ends with the density of the new positions. The
        mDBC pass counts 3: a wall particle sums the fluid around its ghost node, up to two supports away. The wall
        guard counts none: it reads the wall particles' positions of the step's start, which every halo holds."""
        summation = int(cfg.density_model == "summation")
        per_rates = 1 + int(cfg.boundary_model == "adami") + 3 * int(cfg.boundary_model == "mdbc") + summation
        return per_rates, 2 if cfg.integrator == "symplectic" else 1, summation

    @staticmethod
    def refreshes_halfway(scene) -> bool:
        """Whether a step of ``scene`` has a half step whose records :attr:`halfway` can refresh (symplectic)."""
        return Wcsph._pass_chain(scene.solver)[1] == 2

    @staticmethod
    def halo_depth_of(scene, refreshed: bool = False) -> int:
        """Chained passes over neighbours in one step of ``scene``: how many supports away the particles are
        that an update depends on (the halo of a decomposed run). With ``refreshed`` (a symplectic step whose
        halo copies get their half-step records from their owners, :attr:`halfway`), only the passes from the
        half step on count."""
        per_rates, evaluations, resum = Wcsph._pass_chain(scene.solver)
        if refreshed and evaluations == 2:
            return per_rates + resum
        return per_rates * evaluations + resum

    def restrict(self, lower: float, upper: float, margin: float, refreshed: bool = False):
        """Computes rates only where the step of a particle in [lower, upper) along ``consts.own_axis`` depends
        on them (a rank of a decomposed run): each evaluation's region is widened by one support for every pass
        over neighbours that follows it in the step, and by ``margin`` [m] for the particles' motion. With
        ``refreshed`` (see :meth:`halo_depth_of`) the first evaluation covers [lower, upper) alone: every other
        particle's half-step record is replaced by its owner's."""
        per_rates, evaluations, resum = self._pass_chain(self.scene.solver)
        support = self.model.support
        self.needed = []
        for e in range(2):
            after = max(evaluations - 1 - e, 0) * per_rates + resum
            widen = after * support + margin
            self.needed.append((float(lower - widen), float(upper + widen)))
        if refreshed and evaluations == 2:
            self.needed[0] = (float(lower), float(upper))

    @property
    def nbytes(self) -> int:
        """Device memory of the scratch (sorted and half-step records, Adami wall velocities, cell list; the rates
        borrow the cell list's sort buffer) [bytes]."""
        rates = 12 * self.wall_velocity.shape[0]
        mid = self.integrator.mid.nbytes if self.integrator.mid is not None else 0
        return self.sorted.nbytes + mid + rates + self.cells.nbytes

    def set_active(self, n_active: int):
        super().set_active(n_active)
        self.cells.n_active = self.n_active

    def new_state(self) -> State:
        return State(self.n, self.device, previous=self.integrator.needs_history)

    # --- the step --------------------------------------------------------------------------------------
    def step(self, state_in: State, state_out: State, dt: float | None):
        """Advances ``state_in`` by ``dt`` [s] into ``state_out`` (cell-sorted order).

        ``state_out`` may be ``state_in`` (the step first copies it, sorted, into scratch); otherwise
        ``state_in`` is not modified. Also records the stable time step for :meth:`stable_dt`. With ``dt``
        None the step reads its dt and step count from :attr:`dt_step` and :attr:`step_count`, which the
        device clock sets (no host value enters the launches, so the step can be captured in a graph).
        """
        if dt is not None:
            self.dt_step.fill_(float(dt))
            self.step_count.fill_(self.steps_taken)
        self._dt_bound.fill_(1.0e30)
        with self.timer("neighbours"):
            self.sort(state_in)
            if self.integrator.needs_history:
                self.gather_history(state_in, state_out)
        with self.timer("forces"):
            self.rates(self.sorted.rec)
        self.integrator.advance(state_out)
        if self.guard:
            with self.timer("guard"):
                self.hold_walls(state_out)
        if self.shifting:
            with self.timer("shift"):
                self.shift(state_out)
        self.steps_taken += 1
        if self.summation:
            with self.timer("density"):
                self.resum(state_out)

    def prepare(self, state: State):
        self._dt_bound.fill_(1.0e30)
        self.sort(state)
        if self.summation:
            self.reorder_history(state)  # before the rates overwrite the permutation
        self.rates(self.sorted.rec)
        if self.summation:
            self.unpack(state)

    def stable_dt(self) -> float:
        """The largest stable time step [s] from the last evaluated rates (CFL, force and viscous limits)."""
        bound = float(self._dt_bound.numpy()[0])
        return min(self.cfl * bound, self.viscous_dt)

    # --- stages ----------------------------------------------------------------------------------------
    def sort(self, state: State):
        """Neighbours: bins ``state`` by cell and gathers it into the sorted, packed records."""
        self.sorted.sort(self.cells, self.consts, state, self.device)
        self.reach.zero_()

    def gather_history(self, state_in: State, target: State):
        """Verlet: ``state_in``'s v_prev and rho_prev in the cell order of the last :meth:`sort`, into ``target``'s
        x and rho (free once the sort has gathered the records; the cell list's permutation must still be intact,
        so before the rates pass, whose rates borrow its buffer)."""
        wp.launch(
            kn.gather_vectors,
            self.n_active,
            inputs=[self.cells.perm, state_in.v_prev, state_in.rho_prev],
            outputs=[target.x, target.rho],
            device=self.device,
        )

    def reorder_history(self, state: State):
        """Puts ``state``'s Verlet history in the cell order of the last :meth:`sort`, which :meth:`unpack` will
        give the rest of the state (through x and rho, which unpack then overwrites)."""
        if not self.integrator.needs_history:
            return
        self.gather_history(state, state)
        wp.copy(state.v_prev, state.x)
        wp.copy(state.rho_prev, state.rho)

    def density(self, rec: kc.Records):
        """Summation density of ``rec``'s positions, written into its records."""
        kn.launch(
            kw.DENSITY, self.cells, self.reach, self.consts, rec, self._density_in, self._density_out, self.device
        )
        wp.launch(
            kw.set_density, self.n_active, inputs=[self.consts, self.drhodt, rec.x_rho, rec.v_p], device=self.device
        )

    def rates(self, rec: kc.Records, evaluation: int = 0):
        """Density (summation), walls (Adami) and the rates pass: dv/dt, drho/dt and the stable dt bound;
        ``evaluation``: which of the step's rates evaluations this is (0, or 1 for the symplectic half step)."""
        self._rates_in.needed_min, self._rates_in.needed_max = self.needed[evaluation]
        self.complete(rec)
        kn.launch(
            self.rates_pass, self.cells, self.reach, self.consts, rec, self._rates_in, self._rates_out, self.device
        )

    def complete(self, rec: kc.Records):
        """What the records need before a pass over pair forces: summation density, Adami or mDBC wall records."""
        if self.summation:
            self.density(rec)
        if self.adami or self.mdbc:
            walls = kcorr.WALLS if self.adami else kcorr.MDBC
            kn.launch(walls, self.cells, self.reach, self.consts, rec, self._walls_in, self._walls_out, self.device)

    def hold_walls(self, state_out: State):
        """No penetration (``kernels.corrections.GUARD``): the new state's fluid particles kept off the wall
        particles of the step's start."""
        g_in, g_out = self._guard_in, self._guard_out
        g_in.x, g_in.v = g_out.x, g_out.v = state_out.x, state_out.v
        kn.launch(kcorr.GUARD, self.cells, self._no_reach, self.consts, self.sorted.rec, g_in, g_out, self.device)

    def shift(self, state_out: State):
        """Particle shifting of the new state, from the concentration gradient at the step's start."""
        launch_shift(self, self._no_reach, state_out)

    def resum(self, state: State):
        """Leaves ``state`` with the summation density of its own positions."""
        self.sort(state)
        self.reorder_history(state)
        self.density(self.sorted.rec)
        self.unpack(state)

    def boundary_forces(self, state: State):
        """The force [N] (per metre in 2D) the fluid exerts on each boundary particle, (n_boundary, 3) by
        id - n_fluid: the rates pass's fluid-wall pair forces seen from the wall (``kernels.wcsph.wall_force_pass``),
        evaluated on ``state`` (a diagnostic for force probes; the next step sorts again)."""
        if self._wall_force is None:
            self._wall_force = kw.WallForceOutputs()
            self._wall_force.force = wp.zeros(self.n, dtype=wp.vec3, device=self.device)
        self.sort(state)
        rec = self.sorted.rec
        self.complete(rec)
        self._wall_force.force.zero_()
        kn.launch(
            self.wall_force_pass,
            self.cells,
            self.reach,
            self.consts,
            rec,
            self._rates_in,
            self._wall_force,
            self.device,
        )
        return self.by_boundary_id(self.sorted.ids, self._wall_force.force)

    def unpack(self, state: State):
        """Writes the sorted records back into ``state`` (cell order)."""
        s = self.sorted
        wp.launch(
            kn.unpack_records,
            self.n_active,
            inputs=[s.rec.x_rho, s.rec.v_p, s.ids],
            outputs=[state.x, state.v, state.rho, state.ids],
            device=self.device,
        )
