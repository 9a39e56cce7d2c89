"""Damping zones: the fluid's velocity relaxed towards zero inside boxes (wave absorption at a flume's end)."""

import warp as wp
from warp_sph.kernels.constants import SphConstants

wp.set_module_options({"enable_backward": False})


@wp.kernel
def damp_velocity(
    consts: SphConstants,
    x: wp.array[wp.vec3],
    ids: wp.array[int],
    lower: wp.vec3,
    upper: wp.vec3,
    axis: int,
    towards_max: int,
    rate: float,
    dt: wp.array[float],
    v_out: wp.array[wp.vec3],
):
    """v <- v exp(-rate dt f) for fluid particles inside [lower, upper], f = the fraction of the way across the
    zone along ``axis`` (from its min, or from its max when ``towards_max`` is 0) [-]; ``rate`` [1/s], dt =
    ``dt[0]`` [s] (the step's, on the device, so a captured step reads it from the device clock)."""
    i = wp.tid()
    if ids[i] >= consts.n_fluid:
        return
    p = x[i]
    for a in range(3):
        if p[a] < lower[a] or p[a] > upper[a]:
            return
    f = (p[axis] - lower[axis]) / (upper[axis] - lower[axis])
    if towards_max == 0:
        f = 1.0 - f
    v_out[i] = v_out[i] * wp.exp(-(rate * dt[0]) * f)
