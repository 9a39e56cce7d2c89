"""The device clock (``warp_sph.clock``): advancing with the time and the step on the device, captured into one
CUDA graph per frame on a GPU, must be the host loop's run bit for bit.

Reference: ``Simulation.advance_to``'s host loop (dt = min(stable dt, the split remainder), time += dt in
float64, the next dt = min(cfl bound, viscous dt)); the device clock evaluates the same float64 expressions and
hands the integration kernels the same float32 dt, so positions, velocities, densities, time, dt and the step
count must be equal, not close.
"""

import numpy as np
import pytest
import warp as wp

from warp_sph.clock import DeviceClock
from warp_sph.references import scene_file
from warp_sph.scene import load_scene
from warp_sph.schemes.base import StageTimer
from warp_sph.simulation import Simulation, SimulationError


def _sim(name, device, clock, spacing=None, **solver):
    scene = load_scene(scene_file(name))
    if spacing is not None:
        scene.particle_spacing = spacing
    for key, value in solver.items():
        setattr(scene.solver, key, value)
    sim = Simulation(scene, device=device)
    sim.device_clock = clock
    return sim


def _state(sim):
    f, b = sim.fluid(), sim.boundary()
    return sim.time, sim.dt, sim.steps, f["position"], f["velocity"], f["density"], b["position"], b["velocity"]


@pytest.mark.parametrize(
    "name, solver, frames",
    [
        ("dam_break_2d", {}, (0.001, 0.002, 0.0025)),  # symplectic, dynamic walls, frames off the step grid
        ("dam_break_2d", {"integrator": "verlet"}, (0.001, 0.002, 0.0025)),  # the Euler step every 40 steps
        ("taylor_green_2d", {}, (0.02, 0.05)),  # periodic, laminar viscosity (viscous dt), shifting
        ("hydrostatic_2d", {}, (0.01,)),  # Adami walls
        # A moving piston (placed from the clock's time) and a damping zone (the step's dt on the device).
        ("wavemaker_2d", {"spacing": 0.02}, (0.01, 0.025)),
    ],
)
def test_device_clock_is_the_host_loop_bit_for_bit(name, solver, frames, device):
    host, dev = _sim(name, device, False, **solver), _sim(name, device, True, **solver)
    assert DeviceClock.applies(dev)
    for t in frames:
        host.advance_to(t)
        dev.advance_to(t)
        a, b = _state(host), _state(dev)
        assert a[:3] == b[:3], f"t = {t}: (time, dt, steps) host {a[:3]} against device clock {b[:3]}"
        names = ("position", "velocity", "density", "wall position", "wall velocity")
        for x, y, what in zip(a[3:], b[3:], names, strict=True):
            np.testing.assert_array_equal(x, y, err_msg=f"{what} at t = {t}")
    assert dev.steps > 50  # enough steps for the Verlet scheme's Euler step and several frame landings
    # The steps ran from a CUDA graph exactly where one can be captured (CUDA with conditional nodes).
    assert dev.captured_step == (dev.device.is_cuda and wp.is_conditional_graph_supported())
    assert not host.captured_step


@pytest.mark.parametrize(
    "name, spacing, frames",
    [
        ("dam_break_2d", None, (0.01, 0.02)),  # walls, the first steps' long solves, the CFL's dt
        ("taylor_green_2d", None, (0.01, 0.02)),  # every axis periodic (the enclosed solve), shifting's dt bound
        ("wavemaker_2d", 0.02, (0.01, 0.025)),  # the moving piston and the damping zone after the step
    ],
)
def test_dfsph_on_the_device_clock_is_the_host_loop_bit_for_bit(name, spacing, frames, device):
    """DFSPH's solves run as device loops on the clock (``wp.capture_while`` on their convergence, which the host
    loop reads in batches instead); both must take the same sweeps, so the same run. Both start with a neighbour
    list too narrow for the first step: the host loop widens it within the step, the device clock finds the step
    cannot be taken, widens it and takes the step again. Between frames a force probe's host-side sort widens a
    narrow list again, so a captured step (GPU) must be captured anew with the new list."""
    host, dev = (_sim(name, device, clock, spacing=spacing, scheme="dfsph") for clock in (False, True))
    assert DeviceClock.applies(dev)
    for sim in (host, dev):
        sim.scheme.neighbours = sim.scheme._new_list(4)
    for t in frames:
        host.advance_to(t)
        dev.advance_to(t)
        a, b = _state(host), _state(dev)
        assert a[:3] == b[:3], f"t = {t}: (time, dt, steps) host {a[:3]} against device clock {b[:3]}"
        for x, y, what in zip(a[3:], b[3:], ("position", "velocity", "density"), strict=False):
            np.testing.assert_array_equal(x, y, err_msg=f"{what} at t = {t}")
        assert host.scheme.totals["iterations"] == dev.scheme.totals["iterations"]
        for sim in (host, dev):
            sim.scheme.neighbours = sim.scheme._new_list(4)
            sim.wall_forces()  # sorts and records on the host: the list grows outside the clock
    assert dev.scheme.arrays_version == 1 + len(frames)  # the first step's growth, then one per probe
    assert dev.scheme.neighbours.width == host.scheme.neighbours.width > 4
    assert dev.scheme.flag_reads == 0 < host.scheme.flag_reads  # no host read of a solver's flag on the clock
    assert dev.captured_step == (dev.device.is_cuda and wp.is_conditional_graph_supported())


def test_device_clock_stops_at_the_host_loops_collapsed_step():
    """A dt floor crossed mid-frame stops both loops at the same step with the same message."""
    probe = _sim("dam_break_2d", "cpu", False)
    dts = []
    while probe.time < 0.001:
        dts.append(probe.step())
    floor = 0.5 * (dts[0] + min(dts))  # the first step passes it, a later, shorter one does not
    messages = []
    for clock in (False, True):
        sim = _sim("dam_break_2d", "cpu", clock)
        sim.scene.time.dt_min = floor
        with pytest.raises(SimulationError, match="time step collapsed") as err:
            sim.advance_to(0.001)
        messages.append((str(err.value), sim.steps))
    assert messages[0] == messages[1] and messages[0][1] > 0


def test_device_clock_applies_only_where_a_step_needs_nothing_from_the_host():
    assert DeviceClock.applies(_sim("dam_break_2d", "cpu", True))
    assert DeviceClock.applies(_sim("wavemaker_2d", "cpu", True, spacing=0.02))  # walls and damping on the clock
    assert DeviceClock.applies(_sim("dam_break_2d", "cpu", True, scheme="dfsph"))  # its solves as device loops
    timed = _sim("dam_break_2d", "cpu", True)
    timed.scheme.timer = StageTimer(timed.device)  # a stage timer synchronises the device between stages
    assert not DeviceClock.applies(timed)
    assert not _sim("dam_break_2d", "cpu", False)._use_device_clock()


def test_device_clock_is_on_by_default_on_a_gpu_only(device):
    sim = Simulation(load_scene(scene_file("dam_break_2d")), device=device)
    assert sim.device_clock == sim.device.is_cuda
