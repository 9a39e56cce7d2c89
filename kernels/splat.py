"""Particle-to-grid splatting for rendering free surfaces: the SPH volume fraction on a regular grid.

phi(x) = sum_j V_j W(|x - x_j|, h) is 1 inside the fluid and falls to 0 across the free surface over about
one smoothing length, so its 0.5 isosurface is the fluid's surface. A colour field is splatted alongside
and Shepard-normalised (c(x) = sum_j V_j c_j W / phi).
"""

import warp as wp
from warp_sph.kernels.smoothing import KernelParams, kernel_w


@wp.kernel
def splat_fraction(
    grid: wp.uint64,
    k: KernelParams,
    points: wp.array[wp.vec3],
    values: wp.array[float],
    volume: float,
    nodes: wp.array[wp.vec3],
    fraction_out: wp.array[float],
    value_out: wp.array[float],
):
    """Volume fraction and Shepard-interpolated value at every grid node."""
    t = wp.tid()
    x = nodes[t]
    phi = float(0.0)
    acc = float(0.0)
    for j in wp.hash_grid_query(grid, x, k.support):
        w = kernel_w(k, wp.length(x - points[j]))
        phi += w
        acc += w * values[j]
    fraction_out[t] = volume * phi
    value_out[t] = acc / wp.max(phi, 1.0e-30)
