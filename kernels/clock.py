"""The device clock of a captured run (``warp_sph.clock``): the time, the step and the loop condition kept on the
device, so a whole advance to the next frame is one CUDA graph and the host reads nothing per step.

``clock`` (float64, ``CLOCK_SIZE``): time [s], the next stable dt [s], the target time [s], this step's dt [s],
and the time this step ends at [s] (where moving walls are placed after the step, as the host loop places them).
It is float64 because the time sums up to 10^6 steps: in float32 a 1e-5 s step added to 1 s would lose about
1 % of itself. The integration kernels read the step as float32 (``dt_out``), the value the host path passes.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

TIME = wp.constant(0)
DT = wp.constant(1)  # the next stable step
TARGET = wp.constant(2)
STEP = wp.constant(3)  # the step being taken
NOW = wp.constant(4)  # TIME + STEP, the time after the step being taken
CLOCK_SIZE = 5

FLAG_DT_TOO_SMALL = wp.constant(1)
FLAG_NONFINITE = wp.constant(2)
FLAG_RETRY = wp.constant(3)  # the step was not taken (a neighbour list overflowed): the host resizes and goes on


@wp.func
def step_to(time: wp.float64, dt: wp.float64, target: wp.float64):
    """The step from ``time`` with stable step ``dt`` towards ``target`` [s]: dt, shortened to land on the target.
    The host's ``warp_sph.simulation.step_towards``, in float64 on the device: a remainder a little over one step
    is split evenly, so no sliver of a step is left."""
    remaining = target - time
    limit = remaining
    if remaining > dt:
        limit = wp.min(dt, wp.max(wp.float64(0.5) * remaining, remaining - dt))
    return wp.min(dt, limit)


@wp.kernel
def clock_begin(clock: wp.array[wp.float64], dt_out: wp.array[float]):
    """This step's dt, in float64 in the clock and in float32 for the integration kernels."""
    step = step_to(clock[TIME], clock[DT], clock[TARGET])
    clock[STEP] = step
    clock[NOW] = clock[TIME] + step
    dt_out[0] = float(step)


@wp.kernel
def clock_end(
    cfl: wp.float64,
    viscous_dt: wp.float64,
    dt_max: wp.float64,
    dt_min: wp.float64,
    bound: wp.array[float],
    taken: wp.array[int],
    clock: wp.array[wp.float64],
    steps_out: wp.array[int],
    flags_out: wp.array[int],
    go_out: wp.array[int],
):
    """After a step: time += dt, one more step, the next stable dt min(cfl bound, viscous dt, dt_max) from the
    step's bound, and whether to go on (the target not reached, the next dt finite and at least ``dt_min``;
    otherwise ``flags_out`` says why the loop stopped early). A step not ``taken`` (``taken[0]`` 0) changes
    nothing and stops the loop with FLAG_RETRY."""
    if taken[0] == 0:
        flags_out[0] = FLAG_RETRY
        go_out[0] = 0
        return
    time = clock[NOW]
    clock[TIME] = time
    steps_out[0] = steps_out[0] + 1
    b = cfl * wp.float64(bound[0])
    dt = wp.min(wp.min(b, viscous_dt), dt_max)
    clock[DT] = dt
    go = int(1)
    if not (time < clock[TARGET] * wp.float64(1.0 - 1.0e-12) - wp.float64(1.0e-15)):  # simulation.before
        go = 0
    if not wp.isfinite(b):
        flags_out[0] = FLAG_NONFINITE
        go = 0
    elif go == 1 and not (step_to(time, dt, clock[TARGET]) >= dt_min):
        flags_out[0] = FLAG_DT_TOO_SMALL
        go = 0
    go_out[0] = go
