"""Advancing to a frame with the clock on the device: on a GPU, one CUDA graph per frame.

The host loop of :meth:`Simulation.advance_to` reads the stable dt back after every step (a device
synchronisation) and launches every kernel of the step from Python. Here the time, the step's dt and the loop
condition stay on the device (:mod:`warp_sph.kernels.clock`): the loop is ``wp.capture_while`` around one step,
captured once into a CUDA graph with a conditional node, and replayed for every frame with the frame's time as
its target. The host reads the clock once per frame. On the CPU the same loop runs directly (it reads its
condition from host memory), which is how the tests check that the two paths give the same run bit for bit.

It is on by default on a GPU (``Simulation.device_clock``; the captured loop is checked there against the host
loop, bit for bit, by ``pytest -k cuda tests/test_clock.py``) and off on the CPU, where ``device_clock = True``
runs it uncaptured. A step allocates nothing (the cell sort's scans use storage the grid holds), which a
conditional body requires. It applies where a step needs nothing
from the host: one process (no exchange between ranks), a scheme with device-side step inputs (``dt_step``,
``step_count``) and no stage timer. Moving walls are placed from the clock's time after the step
(``kernels.clock.NOW``) and damping zones read the step's dt from the device, as the host loop's step does
with its own values. Escaped particles are removed and blow-ups reported at the frame (and probe
sample) boundaries rather than every ``CHECK_INTERVAL`` steps. DFSPH's solves are device loops inside the step
(nested ``wp.capture_while``); a step that finds it cannot be taken as captured (its neighbour list full) clears
the scheme's ``step_taken``, and the loop stops with ``FLAG_RETRY`` for the host to resize and go on.
"""

import math
import warnings

import numpy as np
import warp as wp

from warp_sph.timeline import before, step_towards


class DeviceClock:
    """The device clock and the captured step loop of one simulation.

    Args:
        sim: The :class:`~warp_sph.simulation.Simulation` it advances.
    """

    def __init__(self, sim):
        from warp_sph.kernels import clock as kc

        self.sim = sim
        self.kc = kc
        dev = sim.device
        self.clock = wp.zeros(kc.CLOCK_SIZE, dtype=wp.float64, device=dev)
        self.flags = wp.zeros(1, dtype=int, device=dev)
        self.go = wp.zeros(1, dtype=int, device=dev)
        self.taken = wp.ones(1, dtype=int, device=dev)  # a scheme without a step_taken flag takes every step
        self.capture = dev.is_cuda and wp.is_conditional_graph_supported()
        self._graphs = {}  # (n_active, the scheme's arrays_version) -> graph

    @property
    def captured(self) -> bool:
        """Whether the step loop is held as a CUDA graph (False on the CPU and where capture failed)."""
        return bool(self._graphs)

    @staticmethod
    def applies(sim) -> bool:
        """Whether ``sim`` can advance with the device clock (module docstring)."""
        scheme = sim.scheme
        return (
            not sim.is_decomposed
            and scheme.dt_step is not None
            and scheme.step_count is not None
            and not scheme.timer.enabled
        )

    def advance_to(self, t: float) -> bool:
        """Steps ``sim`` until its time reaches ``t`` [s] (the last step shortened to land on it). Returns False,
        having done nothing, when the step cannot be captured on this device (the caller then runs the host loop).
        """
        sim, kc = self.sim, self.kc
        while before(sim.time, t):
            flag = self._advance(t)
            if flag is None:
                return False
            if flag != kc.FLAG_RETRY:
                break
            # A step found that it could not be taken as captured (its neighbour list overflowed): the scheme
            # resizes on the host (a new arrays_version, so the graph is captured again) and the loop goes on
            # from that step.
            sim.scheme.resize_for_step()
        return True

    def _advance(self, t: float):
        """One run of the step loop towards ``t``; returns the clock's flag (0: reached ``t``), or None where the
        loop cannot be captured."""
        sim, kc = self.sim, self.kc
        first = step_towards(sim.time, sim.dt, t)
        if not first >= sim.scene.time.dt_min:
            sim._fail_dt(first)
        scheme = sim.scheme
        start = scheme.steps_taken
        self.clock.assign(np.array([sim.time, sim.dt, t, 0.0, sim.time], dtype=np.float64))
        scheme.step_count.fill_(start)
        self.flags.zero_()
        self.go.fill_(1)
        if self.capture:
            # A graph holds the arrays it was captured with: a scheme that replaces one (DFSPH's neighbour list,
            # grown on the clock or by a host-side sort between frames) counts it in arrays_version.
            key = (scheme.n_active, scheme.arrays_version)
            graph = self._graphs.get(key)
            if graph is None:
                graph = self._capture()
                if graph is None:
                    return None
                self._graphs = {key: graph}  # a changed particle count or array invalidates the others
            wp.capture_launch(graph)
        else:
            wp.capture_while(self.go, self._step)
        clock = self.clock.numpy()
        steps = int(scheme.step_count.numpy()[0])
        flag = int(self.flags.numpy()[0])
        sim.time, sim.dt = float(clock[kc.TIME]), float(clock[kc.DT])
        sim.steps += steps - start
        scheme.steps_taken = steps
        if flag == kc.FLAG_DT_TOO_SMALL:
            sim._fail_dt(step_towards(sim.time, sim.dt, t))
        return flag

    def _step(self):
        sim, kc, scheme = self.sim, self.kc, self.sim.scheme
        wp.launch(kc.clock_begin, 1, inputs=[self.clock], outputs=[scheme.dt_step], device=sim.device)
        scheme.step(sim.state, sim.state, None)
        taken = scheme.step_taken  # None unless a step may find it cannot be taken
        if sim.motion is not None or sim._damping:
            if taken is None:
                self._after_step()
            else:
                wp.capture_if(taken, self._after_step)
        viscous = scheme.viscous_dt if math.isfinite(scheme.viscous_dt) else 1.0e300
        wp.launch(
            kc.clock_end,
            1,
            inputs=[
                wp.float64(scheme.cfl),
                wp.float64(viscous),
                wp.float64(scheme.dt_max if math.isfinite(scheme.dt_max) else 1.0e300),
                wp.float64(sim.scene.time.dt_min),
                scheme._dt_bound,
                self.taken if taken is None else taken,
                self.clock,
            ],
            outputs=[scheme.step_count, self.flags, self.go],
            device=sim.device,
        )

    def _after_step(self):
        """What the host loop does after a step: moving walls placed at the step's end time (read from the clock),
        the damping zones with the step's dt."""
        sim, kc, scheme = self.sim, self.kc, self.sim.scheme
        if sim.motion is not None:
            sim.motion.apply(sim.state, None, scheme.n_active, time=self.clock, slot=kc.NOW)
        if sim._damping:
            sim._damp(scheme.dt_step)

    def _capture(self):
        """The step loop as a CUDA graph, or None (with one warning) where capture fails on this device."""
        try:
            with wp.ScopedCapture(device=self.sim.device) as capture:
                wp.capture_while(self.go, self._step)
            return capture.graph
        except Exception as err:  # noqa: BLE001 (any driver or Warp refusal: fall back to the host loop)
            warnings.warn(
                f"the step could not be captured in a CUDA graph ({err}); stepping from the host", stacklevel=3
            )
            self.sim.device_clock = False
            return None
