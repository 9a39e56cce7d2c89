"""The scheme interface every time-stepping method implements, and the stage timer its steps report to."""

import abc
import contextlib
import math
import time

import numpy as np
import warp as wp

from warp_sph.kernels import wcsph as kw
from warp_sph.model import Model, sph_constants
from warp_sph.state import State

_NULL = contextlib.nullcontext()


class StageTimer:
    """Wall time per named stage of a step. Disabled (the default) it costs one call per stage; enabled it
    synchronises the device around each stage, so the times are real but the step is slower (benchmarks).

    Attributes:
        seconds: stage name -> accumulated seconds.
    """

    def __init__(self, device=None):
        self.device = device
        self.seconds = {}

    @property
    def enabled(self) -> bool:
        return self.device is not None

    def __call__(self, stage: str):
        return self._timed(stage) if self.device is not None else _NULL

    @contextlib.contextmanager
    def _timed(self, stage):
        wp.synchronize_device(self.device)
        start = time.perf_counter()
        yield
        wp.synchronize_device(self.device)
        self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - start


def reach(model: Model) -> tuple:
    """``(lower, upper)`` 3-vectors [m] of every place a particle of ``model`` can be: the domain (fluid that
    leaves it is removed), the wall particles and the region moving walls sweep; along periodic axes one period
    from the domain's lower end."""
    d = model.dimensions
    lower, upper = np.zeros(3), np.zeros(3)
    lower[:d] = np.minimum(model.x[:, :d].min(axis=0), model.domain_min[:d])
    upper[:d] = np.maximum(model.x[:, :d].max(axis=0), model.domain_max[:d])
    if model.swept is not None:
        lower[:d] = np.minimum(lower[:d], model.swept[0][:d])
        upper[:d] = np.maximum(upper[:d], model.swept[1][:d])
    period = model.period if model.period is not None else np.zeros(3)
    return np.where(period > 0, model.domain_min, lower), upper


class Scheme(abc.ABC):
    """A time-stepping method over one scene's particles on one device.

    The constructor allocates everything the scheme needs; :meth:`step` only launches kernels (no
    allocation, no host synchronisation except where a subclass says), so a step can be captured in a
    CUDA graph.

    Args:
        model: Particles and constants from :func:`warp_sph.builder.build`.
        scene: The validated scene (its ``solver`` and ``material`` sections).
        device: Warp device.
        capacity: Particles the state holds (default: the model's); a rank of a decomposed run holds its
            own particles and the halo copies of its neighbours', fewer than the model's.
        bounds: ``(lower, upper)`` 3-vectors [m] that the cell grid must cover, or None for every place a
            particle of the model can reach (the domain, the walls, where moving walls go).
        align: ``(k, origin)`` of the whole domain's cell grid, whose part a rank's grid is (None: its own).

    Attributes:
        consts: The device constants (:class:`~warp_sph.kernels.constants.SphConstants`).
        timer: The :class:`StageTimer` the stages report to (replace it to profile).
        weakly_compressible: Class attribute: True where the time step follows the sound speed c0 (the run
            then warns when its compression shows that c0 is too low).
        steps_taken: Steps since the start of the run (restored on resume).
        halfway: None, or a callable a step calls with its half-step records (``Records``) and their particle
            ids before evaluating them, where the scheme has a half step (a decomposed run refreshes its halo
            copies there; it may synchronise and communicate, so a run that sets it is not captured).
        dt_max: Class attribute unless the scheme bounds its step: the longest step [s] (the device clock's
            ``clock_end`` bounds the next dt by it).
        step_taken: Class attribute None unless a step may find, on the device clock, that it cannot be taken:
            then a (1,) int array the step clears (``warp_sph.clock``: the clock stops and calls
            ``resize_for_step``).
        arrays_version: Counts the arrays a step uses being replaced (a captured graph holds the old ones).
        dt_step, step_count: Class attributes None unless the step reads its dt [s] and the steps taken before
            it from the device: then (1,) float and (1,) int arrays (the device clock runs only such a scheme).

    A new scheme implements the abstract methods; every other method and attribute here has a default that says
    the scheme lacks that ability (force probes, moving-wall accelerations, decomposed runs, the device clock),
    and the driver asks through these defaults, never by probing for attributes.
    """

    weakly_compressible = True
    dt_max = math.inf
    step_taken = None
    arrays_version = 0
    dt_step = None
    step_count = None

    @staticmethod
    def halo_depth_of(scene, refreshed: bool = False) -> int | None:
        """Supports of halo a rank of a decomposed run needs for one step of ``scene``; None: the scheme does not
        run on several ranks (the default)."""
        return None

    def restrict(self, lower: float, upper: float, margin: float, refreshed: bool = False) -> None:
        """Limits the work to what a rank's own particles in [lower, upper) need (a decomposed run); by default
        the scheme works on every particle it holds."""
        return None

    def idle_scratch(self, dtype, length: int) -> wp.array | None:
        """``length`` elements of ``dtype`` that are free between steps (a decomposed run's exchange borrows
        them), or None (the default: the exchange goes through the host)."""
        return None

    def attach_motion(self, motion) -> None:
        """Lets the scheme read the moving walls' own accelerations (``motion``: a
        :class:`warp_sph.motion.Motion`); by default it needs none."""
        return None

    def __init__(self, model: Model, scene, device, capacity: int = None, bounds: tuple = None, align: tuple = None):
        self.model = model
        self.scene = scene
        self.device = wp.get_device(device)
        self.n = int(capacity) if capacity is not None else model.n
        self.n_active = self.n  # particles [0, n_active) take part; escaped fluid particles follow them
        self._probe_pressure = None  # pressure_array's output, allocated on its first call
        self.bounds = bounds if bounds is not None else reach(model)
        self.align = align
        self.n_fluid = model.n_fluid
        self.consts = sph_constants(model, scene.solver, scene.material.viscosity)
        self.timer = StageTimer()
        self.steps_taken = 0
        self.halfway = None
        self._check_count = wp.zeros(3, dtype=int, device=self.device)
        self._check_first = wp.zeros(2, dtype=int, device=self.device)
        self._check_speed2 = wp.zeros(1, dtype=float, device=self.device)

    @abc.abstractmethod
    def new_state(self) -> State:
        """A state laid out for this scheme."""

    @abc.abstractmethod
    def prepare(self, state: State) -> None:
        """Makes a freshly uploaded ``state`` consistent and records its stable time step."""

    @abc.abstractmethod
    def step(self, state_in: State, state_out: State, dt: float) -> None:
        """Advances ``state_in`` by ``dt`` [s] into ``state_out`` (which may be ``state_in``)."""

    @abc.abstractmethod
    def stable_dt(self) -> float:
        """The largest stable time step [s] for the next step."""

    @property
    def nbytes(self) -> int:
        """Device memory of the scheme's scratch [bytes]."""
        return 0

    def set_active(self, n_active: int) -> None:
        """Only particles [0, n_active) of the state take part from now on (the rest have escaped)."""
        self.n_active = int(n_active)

    def boundary_forces(self, state: State) -> np.ndarray:
        """The force [N] (per metre in 2D) the fluid exerts on each boundary particle, (n_boundary, 3) by
        id - n_fluid (force probes). Optional: a scheme without it cannot run force probes."""
        raise NotImplementedError(f"{type(self).__name__} does not compute wall forces (force probes)")

    def by_boundary_id(self, ids: wp.array, values: wp.array) -> np.ndarray:
        """Host copy of a per-particle vector (``values``, in the order of ``ids``: records or a state) on the
        active boundary particles, (n_boundary, 3) by id - n_fluid, as :meth:`boundary_forces` returns forces."""
        ids = ids.numpy()[: self.n_active]
        values = values.numpy()[: self.n_active]
        out = np.zeros((self.model.n - self.n_fluid, 3))
        wall = ids >= self.n_fluid
        out[ids[wall] - self.n_fluid] = values[wall]
        return out

    def solver_state(self) -> dict:
        """Host copies of what the scheme carries from step to step besides the state (a checkpoint stores them
        and :meth:`restore_solver_state` puts them back, so a resumed run is the uninterrupted one); names must
        not clash with the state's arrays. None here."""
        return {}

    def restore_solver_state(self, arrays: dict) -> None:
        """Takes back what :meth:`solver_state` returned, from a checkpoint's ``arrays`` (absent keys: a
        checkpoint written without them, the scheme starts afresh)."""
        del arrays  # a scheme without solver state has nothing to take back

    def stats(self) -> dict:
        """Scheme-specific numbers for the progress line and run.json (e.g. iterations per step)."""
        return {}

    def pressure(self, rho: np.ndarray) -> np.ndarray:
        """Pressure [Pa] of host densities [kg/m^3] (a scheme with an equation of state)."""
        return self.model.pressure(rho)

    def pressure_of(self, state: State) -> np.ndarray:
        """Pressure [Pa] of the particles ``[0, n_active)`` of ``state``, in its order (host array)."""
        return self.pressure(state.rho.numpy()[: self.n_active])

    def pressure_array(self, state: State, n: int) -> wp.array:
        """Pressure [Pa] of the particles ``[0, n)`` of ``state`` (its order) as a device array (device-side
        probes); valid until the next call. Here the equation of state of each density, as :meth:`pressure`.
        ``state`` may be another than the scheme's own (a decomposed run's gathered fluid)."""
        if self._probe_pressure is None or self._probe_pressure.shape[0] < n:
            self._probe_pressure = wp.zeros(max(n, 1), dtype=float, device=self.device)
        m = self.model
        wp.launch(
            kw.tait_pressure_of,
            n,
            inputs=[wp.float64(m.rho0), wp.float64(m.b_tait), state.rho],
            outputs=[self._probe_pressure],
            device=self.device,
        )
        return self._probe_pressure

    def check(self, state: State) -> tuple:
        """Counts fluid particles that are non-finite, outside the domain, or compressed.

        Returns:
            ``(nonfinite, first_nonfinite, outside, first_outside, max_speed, compressed)``, first ids as original
            particle indices (-1: none), max_speed the fastest finite fluid particle's speed [m/s], compressed the
            number of fluid particles denser than rho0 by more than ``kernels.wcsph.COMPRESSION_LIMIT``.
        """
        self._check_count.zero_()
        self._check_speed2.zero_()
        self._check_first.fill_(self.n_fluid)
        wp.launch(
            kw.check_fluid,
            self.n_active,
            inputs=[self.consts, state.x, state.v, state.rho, state.ids],
            outputs=[self._check_count, self._check_first, self._check_speed2],
            device=self.device,
        )
        c = self._check_count.numpy()
        f = self._check_first.numpy()
        first = [int(x) if x < self.n_fluid else -1 for x in f]
        speed = float(np.sqrt(self._check_speed2.numpy()[0]))
        return (
            int(c[kw.CHECK_NONFINITE]),
            first[0],
            int(c[kw.CHECK_OUTSIDE]),
            first[1],
            speed,
            int(c[kw.CHECK_COMPRESSED]),
        )
