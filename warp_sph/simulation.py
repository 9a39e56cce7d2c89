"""The public driver: a scene built on a device, advanced step by step or to a time, read as NumPy."""

import math
import os
import pathlib
import sys
import time as _time

import numpy as np
import warp as wp

from warp_sph import registry
from warp_sph.builder import build, check_size
from warp_sph.errors import SceneError, SimulationError
from warp_sph.scene import Scene, load_scene
from warp_sph.timeline import before, step_towards

# Steps between two blow-up checks; frames are always checked before they are written.
CHECK_INTERVAL = 25
# A weakly compressible run warns once more than this fraction of its fluid is compressed by more than 3 %
# (kernels.wcsph.COMPRESSION_LIMIT): the sound speed is too low for the flow. Measured on the 2D dam break at
# a/20 (c0 = F x the surge 2 sqrt(2 g a), against F = 20): at F = 10 (auto, the fastest particle at Mach 0.10)
# 99 % of the fluid within 0.8 % of rho0 and the front within 1.6 %; F = 5 (Mach 0.23) 1.8 % and 2.5 %; F = 3
# (Mach 0.54) 4.2 % and 4.1 %; F = 2 (Mach 0.63) 8.5 % and 6.6 %. A splash faster than c0 / 10 alone compresses
# nothing and moves nothing else, so the Mach number itself is not the test.
COMPRESSED_FRACTION = 0.01


def init_warp(verbose: bool = False):
    """Initialises Warp. Unless ``verbose``, its banner, module-load lines and the CUDA driver warning that a
    machine without a GPU prints are kept off the terminal (only warnings and errors of Warp's log remain)."""
    if getattr(init_warp, "done", False):
        return
    wp.config.log_level = wp.LOG_INFO if verbose else wp.LOG_WARNING
    if verbose:
        wp.init()
    else:
        # The driver warning comes from native code on file descriptor 2: silence it for init only.
        sys.stderr.flush()
        saved = os.dup(2)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 2)
                wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
    init_warp.done = True


def default_device() -> str:
    """``cuda:0`` when Warp sees a GPU, else ``cpu``."""
    init_warp()
    return "cuda:0" if wp.is_cuda_available() else "cpu"


class Simulation:
    """A simulation of one scene on one device, by the scheme the scene names (``solver.scheme``).

    Args:
        scene: A :class:`~warp_sph.scene.Scene`, a path to a YAML file, or a scene dict.
        device: Warp device name (``cpu``, ``cuda:0``); default: the GPU if there is one.

    Example:
        >>> sim = Simulation("scenes/dam_break_2d.yaml", device="cpu")
        >>> sim.run(0.1, on_frame=lambda s, k: print(k, s.time))
        >>> sim.fluid()["position"].shape
    """

    def __init__(self, scene, device=None):
        init_warp()
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        self.device = wp.get_device(device or default_device())
        check_size(self.scene, self.device)  # before any allocation: refuse what cannot fit
        self.model = build(self.scene)
        try:
            self.scheme = self._new_scheme()
        except ValueError as err:  # the cell grid refuses a domain it cannot cover within bounded memory
            raise SceneError("domain", str(err), self.scene.source) from None
        # One state, advanced in place: the scheme's sorted scratch holds the previous values.
        self.state = self.scheme.new_state()
        self._upload_initial()
        # Damping zones as launch arguments (lower, upper, axis, towards_max, strength), built once.
        d = self.model.dimensions
        self._damping = []
        for z in self.scene.damping:
            lo, hi = np.full(3, -1e30), np.full(3, 1e30)
            lo[:d], hi[:d] = z.min, z.max
            self._damping.append(
                (wp.vec3(*lo.tolist()), wp.vec3(*hi.tolist()), "xyz".index(z.axis), int(z.towards == "max"), z.strength)
            )
        self._step_dt = wp.zeros(1, dtype=float, device=self.device)  # the step's dt [s], for the damping zones
        self.motion = None
        if any(b.motion is not None for b in self.scene.boundaries):
            from warp_sph.motion import Motion

            self.motion = Motion(self.scene, self.model, self.scheme.consts, self.device)
            self._attach_motion()
            self.motion.apply(self.state, 0.0, self.scheme.n_active)
        self.time = 0.0
        self.steps = 0
        self.scheme.prepare(self.state)
        self.dt = self._stable_dt()
        self.wall_time = 0.0
        # advance_to on the device clock (warp_sph.clock) where it applies: on by default on a GPU, where it runs
        # as one CUDA graph per frame; off on the CPU, where the same loop gains nothing and checks less often.
        self.device_clock = self.device.is_cuda
        self._clock = None
        self.resumed_frame = None
        self.checkpoint_every = None  # frames between the checkpoints a driver writes (kept in each checkpoint)
        self.escaped = []  # (time, id, x, v, rho) of each fluid particle removed for leaving the domain
        self.max_speed = 0.0  # fastest fluid speed seen by the checks [m/s]
        self._mach_warned = False

    @classmethod
    def from_checkpoint(cls, path, device=None, **kwargs) -> "Simulation":
        """Rebuilds a simulation from a checkpoint written by :func:`warp_sph.checkpoint.save` (``kwargs`` go to
        the constructor)."""
        from warp_sph import checkpoint

        meta, arrays = checkpoint.load(path)
        scene = load_scene(meta["scene"], base_dir=pathlib.Path(meta["base_dir"]))
        scene.source = meta["source"]
        sim = cls(scene, device=device, **kwargs)
        if len(arrays["x"]) != sim.model.n:
            raise ValueError(f"{path}: checkpoint holds {len(arrays['x'])} particles, the scene builds {sim.model.n}")
        sim.time, sim.dt = float(arrays["clock"][0]), float(arrays["clock"][1])
        sim.steps = int(meta["steps"])
        sim.scheme.steps_taken = sim.steps
        sim.wall_time = float(meta["wall_time"])
        sim.resumed_frame = int(meta["frame"])
        sim.checkpoint_every = meta.get("checkpoint_every")
        sim.max_speed = float(meta.get("max_speed", 0.0))
        sim.escaped = [tuple(row) for row in arrays.get("escaped", np.zeros((0, 0))).tolist()]
        sim._restore(arrays, int(meta.get("n_active", sim.model.n)))
        return sim

    # --- what a decomposed run (warp_sph.parallel) replaces -----------------------------------------------
    @property
    def is_root(self) -> bool:
        """Whether this process writes the output (the only one here; rank 0 of a decomposed run)."""
        return True

    def _new_scheme(self):
        """The scene's scheme over every particle of the model."""
        scheme = registry.resolve(registry.SCHEMES, self.scene.solver.scheme)
        return scheme(self.model, self.scene, self.device)

    def _upload_initial(self):
        """Puts the model's particles into the state."""
        self.state.upload(self.model.x, self.model.v, self.model.rho)

    def _restore(self, arrays: dict, n_active: int):
        """Puts a checkpoint's particle arrays (``checkpoint.load``) into the state; the first ``n_active``
        take part."""
        previous = (arrays["v_prev"], arrays["rho_prev"]) if "v_prev" in arrays else None
        self.state.upload(arrays["x"], arrays["v"], arrays["rho"], arrays["ids"], previous)
        self.scheme.set_active(n_active)
        self.scheme.restore_solver_state(arrays)

    def _attach_motion(self):
        """Lets the scheme see the walls' own accelerations (Adami walls), if it can."""
        if self.motion is not None:
            self.scheme.attach_motion(self.motion)

    def _exchange(self):
        """Before each step, what other ranks must see of this one's particles (nothing for one rank)."""

    def _stable_dt(self) -> float:
        """The next step's stable time step [s] (over every rank of a decomposed run)."""
        return self.scheme.stable_dt()

    def checkpoint_arrays(self) -> tuple:
        """``(arrays, n_active)``: every particle's state arrays as host copies, as a checkpoint stores them
        (particles ``[0, n_active)`` take part, escaped ones follow)."""
        arrays = {name: arr.numpy().copy() for name, arr in self.state.arrays().items()}
        return {**arrays, **self.scheme.solver_state()}, int(self.scheme.n_active)

    def wall_forces(self) -> tuple:
        """``(force, x)``: the force [N] (per metre in 2D) the fluid exerts on each boundary particle and its
        position [m], both (n_boundary, 3) by id - n_fluid (force probes)."""
        force = self.scheme.boundary_forces(self.state)
        return force, self.scheme.by_boundary_id(self.state.ids, self.state.x)

    # --- sizes ---------------------------------------------------------------------------------------
    @property
    def n_fluid(self) -> int:
        return self.model.n_fluid

    @property
    def n_boundary(self) -> int:
        return self.model.n_boundary

    # --- advancing -----------------------------------------------------------------------------------
    def step(self, max_dt: float = math.inf) -> float:
        """Advances one adaptive time step, at most ``max_dt`` [s]. Returns the step taken [s]."""
        dt = min(self.dt, max_dt)
        if not dt >= self.scene.time.dt_min:
            self._fail_dt(dt)
        self._exchange()
        self.scheme.step(self.state, self.state, dt)
        self.time += dt
        if self.motion is not None:
            self.motion.apply(self.state, self.time, self.scheme.n_active)
        if self._damping:
            self._step_dt.fill_(dt)
            self._damp(self._step_dt)
        self.steps += 1
        self.dt = self._stable_dt()
        if self.steps % CHECK_INTERVAL == 0 or not math.isfinite(self.dt):
            self.check()
        return dt

    def _damp(self, dt: wp.array):
        """Relaxes the fluid's velocity in the scene's damping zones by exp(-strength f dt), dt = ``dt[0]`` [s] on
        the device (and the Verlet history with it, or the next step would restore it)."""
        from warp_sph.kernels import damping as kd

        for lower, upper, axis, towards_max, strength in self._damping:
            for v in (self.state.v, self.state.v_prev):
                if v is None:
                    continue
                wp.launch(
                    kd.damp_velocity,
                    self.scheme.n_active,
                    inputs=[
                        self.scheme.consts,
                        self.state.x,
                        self.state.ids,
                        lower,
                        upper,
                        axis,
                        towards_max,
                        float(strength),
                        dt,
                    ],
                    outputs=[v],
                    device=self.device,
                )

    @property
    def is_decomposed(self) -> bool:
        """Whether this process steps one subdomain of a decomposed run (whose steps exchange with other ranks)."""
        return False

    def advance_to(self, t: float):
        """Steps until the simulated time reaches ``t`` [s] exactly (the last step is shortened).

        With the device clock (:attr:`device_clock` True) the steps run with the time on the device, on a GPU
        as one CUDA graph (:mod:`warp_sph.clock`); otherwise from this loop, which reads the stable dt back
        every step.
        """
        start = _time.perf_counter()
        steps = self.steps
        on_device = self._use_device_clock() and self._clock.advance_to(t)
        if not on_device:
            while before(self.time, t):
                self.step(step_towards(self.time, self.dt, t))
        self.time = max(self.time, t)
        self.wall_time += _time.perf_counter() - start
        # The device loop checks nothing on the host: do here what the host loop's step does every CHECK_INTERVAL.
        if on_device and (self.steps // CHECK_INTERVAL != steps // CHECK_INTERVAL or not math.isfinite(self.dt)):
            self.check()

    @property
    def captured_step(self) -> bool:
        """Whether :meth:`advance_to` replays its steps from a CUDA graph (the device clock on, and captured)."""
        return bool(self.device_clock) and self._clock is not None and self._clock.captured

    def _use_device_clock(self) -> bool:
        """Whether :meth:`advance_to` runs on the device clock: where :attr:`device_clock` is True and the step
        needs nothing from the host (``DeviceClock.applies``). On by default on a GPU (checked there against the
        host loop bit for bit: ``tests/test_clock.py`` under ``-k cuda``); on the CPU, where it runs uncaptured,
        only when asked."""
        from warp_sph.clock import DeviceClock

        if not self.device_clock or not DeviceClock.applies(self):
            return False
        if self._clock is None:
            self._clock = DeviceClock(self)
        return True

    def run(self, end_time=None, on_frame=None, fps=None, on_sample=None, sample_fps=None):
        """Runs to ``end_time`` [s] (default: the scene's), calling ``on_frame(sim, index)`` at each frame and
        ``on_sample(sim)`` at each probe sample.

        Frames fall at ``index / fps`` (default fps: the scene's ``output.fps``), frame 0 being the start;
        samples at ``k / sample_fps`` (default: the scene's ``output.probe_fps``, auto = 10 per frame).
        """
        end = self.scene.time.end if end_time is None else float(end_time)
        fps = self.scene.output.fps if fps is None else float(fps)
        if sample_fps is None:
            sample_fps = self.scene.output.probe_fps
            sample_fps = 10.0 * fps if sample_fps == "auto" else float(sample_fps)
        streams = [(fps, on_frame, True)] + ([(sample_fps, on_sample, False)] if on_sample is not None else [])
        # Next event index of each stream: frames at k / fps, samples at k / sample_fps.
        nxt = [int(math.floor(self.time * r + 1e-9)) + 1 for r, _, _ in streams]
        if self.steps == 0 and self.time == 0.0:
            self.check()
            for _, callback, is_frame in streams:
                if callback is not None:
                    callback(self, 0) if is_frame else callback(self)
        while True:
            times = [k / r for k, (r, _, _) in zip(nxt, streams, strict=True)]
            t = min(times)
            if t > end * (1.0 + 1e-12):
                break
            self.advance_to(t)
            self.check()
            for s, (_r, callback, is_frame) in enumerate(streams):
                if abs(times[s] - t) <= 1e-12 * max(1.0, t):
                    if callback is not None:
                        callback(self, nxt[s]) if is_frame else callback(self)
                    nxt[s] += 1
        if self.time < end * (1.0 - 1e-12):
            # The end falls between frames: step to it and write the final state as the last frame.
            self.advance_to(end)
            self.check()
            if on_frame is not None:
                on_frame(self, nxt[0])

    # --- checks --------------------------------------------------------------------------------------
    def check(self):
        """Stops the run on non-finite values; removes fluid particles that left the domain and stops only when
        more than ``stop.escaped_fraction`` of the fluid has; warns once when the sound speed is too low for the
        flow (``COMPRESSED_FRACTION``).

        Raises:
            SimulationError: saying when, where and the likely cause.
        """
        bad, first_bad, out, _first_out, speed, compressed = self._check_counts()
        self.max_speed = max(self.max_speed, speed)
        # An incompressible scheme has no c0 to outrun.
        fraction = compressed / max(self.n_fluid, 1)
        if self.scheme.weakly_compressible and fraction > COMPRESSED_FRACTION and not self._mach_warned:
            self._mach_warned = True
            self._warn(
                f"at t = {self.time:.6g} s {100 * fraction:.2g} % of the fluid is compressed by more than 3 % "
                f"(the fastest particle moves at {speed:.3g} m/s, Mach {speed / self.model.c0:.2f} for c0 = "
                f"{self.model.c0:.3g} m/s): the sound speed is too low for this flow, so its pressures and "
                "motion err by several per cent; raise solver.expected_max_speed (or solver.sound_speed)"
            )
        if bad == 0 and out == 0:
            return
        where = f"at t = {self.time:.6g} s, step {self.steps}"
        if self.scheme.weakly_compressible:
            cause = (
                f"the time step ({self.dt:.3g} s) may be too large for the sound speed c0 = {self.model.c0:.3g} m/s, "
                "or the scene's velocities exceed what c0 resolves (Mach > 0.1); raise solver.expected_max_speed or "
                "solver.sound_speed, or lower solver.cfl"
            )
        else:  # an incompressible scheme: no sound speed; its step follows the fastest particle
            cause = (
                f"the time step ({self.dt:.3g} s) may be too large for the pressure solve; lower solver.cfl or "
                "solver.dt_max, or raise solver.max_iterations"
            )
        if bad:
            first = self._nonfinite_ids()[:3] or [first_bad]
            raise SimulationError(
                f"simulation blew up {where}: {bad} fluid particle(s) have non-finite position, velocity or "
                f"density (first ids {first}); likely cause: {cause}"
            )
        self._remove_escaped(where, cause)

    def _check_counts(self) -> tuple:
        """``(nonfinite, first_nonfinite, outside, first_outside, max_speed)`` of the fluid (``Scheme.check``)."""
        return self.scheme.check(self.state)

    def _nonfinite_ids(self) -> list:
        """Sorted ids of the fluid particles with a non-finite position."""
        x, _v, _rho, ids = self._active_host()
        return np.sort(ids[(ids < self.n_fluid) & ~np.isfinite(x).all(axis=1)]).tolist()

    def _owned_rows(self, x: np.ndarray) -> np.ndarray:
        """Which of the particles at ``x`` (n, 3) this process owns (all; a rank: those in its slab)."""
        return np.ones(len(x), dtype=bool)

    def _gathered_by_id(self, ids, *arrays) -> tuple:
        """``ids`` and ``arrays`` (rows of this process's particles) of every process, sorted by id."""
        order = np.argsort(ids, kind="stable")
        return (ids[order], *(a[order] for a in arrays))

    def _active_host(self):
        """Host copies of the active particles' x, v, rho and ids (state order)."""
        n = self.scheme.n_active
        st = self.state
        return st.x.numpy()[:n].copy(), st.v.numpy()[:n].copy(), st.rho.numpy()[:n].copy(), st.ids.numpy()[:n].copy()

    def _remove_escaped(self, where, cause):
        """Moves fluid particles outside the domain behind the active ones (they no longer take part), keeps
        their last state in :attr:`escaped`, and stops the run if too many have escaped."""
        d = self.model.dimensions
        lo, hi = self.model.domain_min[:d], self.model.domain_max[:d]
        x, v, rho, ids = self._active_host()
        out = (ids < self.n_fluid) & np.any((x[:, :d] < lo) | (x[:, :d] > hi), axis=1) & self._owned_rows(x)
        # Every rank's escaped particles (one rank: these), by id.
        out_ids, out_x, out_v, out_rho = self._gathered_by_id(ids[out], x[out], v[out], rho[out])
        k = len(out_ids)
        total = len(self.escaped) + k
        limit = self.scene.stop.escaped_fraction * self.n_fluid
        if total > limit:
            esc = out_x[:, :d].astype(float)
            box = np.round(esc.min(axis=0), 5).tolist(), np.round(esc.max(axis=0), 5).tolist()
            sample = "; ".join(f"{i}: {np.round(p, 5).tolist()}" for i, p in list(zip(out_ids, esc, strict=True))[:3])
            raise SimulationError(
                f"fluid left the domain {where}: {total} particle(s) outside domain {lo.tolist()}..{hi.tolist()}, "
                f"more than stop.escaped_fraction = {self.scene.stop.escaped_fraction:g} of the fluid "
                f"({limit:.4g} particles; the latest {k} in the box {box[0]}..{box[1]}; first ids and positions "
                f"{sample}); likely cause: a wall missing or too thin, the domain too small for the flow, or {cause}"
            )
        for pid, xi, vi, ri in zip(out_ids, out_x, out_v, out_rho, strict=True):
            self.escaped.append((float(self.time), int(pid), *xi[:d].tolist(), *vi[:d].tolist(), float(ri)))
        n = self.scheme.n_active
        keep = np.flatnonzero(~out)
        order = np.concatenate([keep, np.flatnonzero(out)])
        st = self.state
        for arr in st.arrays().values():
            host = arr.numpy()
            host[:n] = host[:n][order]
            arr.assign(host)
        self.scheme.set_active(len(keep))
        self._warn(
            f"{where} {k} fluid particle(s) left the domain and were removed ({total} so far, "
            f"{total / self.n_fluid:.2g} of the fluid; the run stops above stop.escaped_fraction = "
            f"{self.scene.stop.escaped_fraction:g})"
        )

    def _warn(self, message: str):
        """Prints a warning on standard error (rank 0 only, in a decomposed run)."""
        if self.is_root:
            print(f"warning: {message}", file=sys.stderr, flush=True)

    def _fail_dt(self, dt):
        raise SimulationError(
            f"time step collapsed at t = {self.time:.6g} s, step {self.steps}: dt = {dt:.3g} s is below "
            f"time.dt_min = {self.scene.time.dt_min:.3g} s; the flow is becoming unstable (particles too close "
            "or accelerations too large): lower solver.cfl or check the geometry"
        )

    def write_escaped(self, directory) -> None:
        """Writes the last state of every removed particle to ``DIR/escaped.csv`` (nothing if none escaped)."""
        if not self.escaped:
            return
        axes = "xyz"[: self.model.dimensions]
        header = ",".join(["time", "id", *axes, *(f"v{a}" for a in axes), "rho"])
        lines = [header] + [",".join(f"{v:.9g}" for v in row) for row in self.escaped]
        with open(pathlib.Path(directory) / "escaped.csv", "w", encoding="utf-8") as f:
            f.write("\n".join(lines) + "\n")

    # --- reading -------------------------------------------------------------------------------------
    def fluid(self) -> dict:
        """Fluid particles that take part (escaped ones excluded) as NumPy arrays, in original order and named
        as the exporters' fields: ``position`` (n, d) [m] (the state's x), ``velocity`` (n, d) [m/s] (v),
        ``density`` (n,) [kg/m^3] (rho), ``pressure`` (n,) [Pa]."""
        return self._arrays(fluid=True)

    def boundary(self) -> dict:
        """Boundary particles as NumPy arrays: the keys of :meth:`fluid` and ``body``, the index of the boundary
        (in the scene's ``boundaries`` order) each particle belongs to (None on ranks other than 0)."""
        walls = self._arrays(fluid=False)
        if walls is not None:
            first = np.array([start for start, _end in self.model.bodies.values()], dtype=np.int64)
            ids = self.n_fluid + np.arange(len(walls["density"]))  # boundary ids in order: never removed
            walls["body"] = (np.searchsorted(first, ids, side="right") - 1).astype(np.int32)
        return walls

    def _arrays(self, fluid: bool):
        # The scheme keeps particles sorted by cell; put them back in their original order (this also copies,
        # which matters on the CPU, where .numpy() is a view of memory that the next step overwrites).
        d = self.model.dimensions
        n = self.scheme.n_active
        ids = self.state.ids.numpy()[:n]
        order = np.argsort(ids, kind="stable")
        n_f = int(np.searchsorted(ids[order], self.n_fluid))  # fluid ids come first
        sel = order[:n_f] if fluid else order[n_f:]
        rho = self.state.rho.numpy()[:n][sel]
        return {
            "position": self.state.x.numpy()[:n][sel, :d],
            "velocity": self.state.v.numpy()[:n][sel, :d],
            "density": rho,
            "pressure": self.scheme.pressure_of(self.state)[sel],
        }

    def run_info(self, resume: bool = False):
        """What an exporter needs to know of this run (:class:`warp_sph.io.exporters.RunInfo`); with ``resume``,
        numbering continues after the frame this simulation was resumed from."""
        from warp_sph.io.exporters import RunInfo

        m = self.model
        first = self.resumed_frame + 1 if resume and self.resumed_frame is not None else 0
        return RunInfo(
            name=self.scene.name,
            fps=float(self.scene.output.fps),
            dimensions=m.dimensions,
            up_axis=m.up_axis,
            dp=m.dp,
            # c0 / 10: the largest speed the sound speed is chosen to resolve (Mach 0.1).
            speed_scale=m.c0 / 10.0,
            boundary=self.boundary(),
            first_frame=first,
            resume=resume,
        )

    @property
    def device_bytes(self) -> int:
        """Device memory of the simulation's arrays: its state and the solver's scratch [bytes]."""
        return self.state.nbytes + self.scheme.nbytes

    def summary(self) -> dict:
        """Sizes and counters of the run, as written to ``run.json``."""
        m = self.model
        # An incompressible scheme has no sound speed (the model's c0 is WCSPH's, unused there).
        acoustic = self.scheme.weakly_compressible
        return {
            "scene": self.scene.name,
            "dimensions": m.dimensions,
            "particles_fluid": int(m.n_fluid),
            "particles_boundary": int(m.n_boundary),
            "particle_spacing": m.dp,
            "smoothing_length": m.h,
            "kernel": self.scene.solver.kernel,
            "scheme": self.scene.solver.scheme,
            **({"sound_speed": m.c0, "sound_speed_reason": m.c0_reason} if acoustic else {}),
            "max_speed": float(self.max_speed),
            **({"max_mach": float(self.max_speed / m.c0)} if acoustic else {}),
            "escaped": len(self.escaped),
            "steps": int(self.steps),
            "simulated_time": float(self.time),
            "wall_time_s": float(self.wall_time),
            "fps": float(self.scene.output.fps),
            "device": str(self.device),
            "device_name": self.device.name,
            **self.scheme.stats(),
        }
