"""Prescribed rigid motion of walls: each moving body's particles placed and given their velocity at time t."""

import warp as wp
from warp_sph.kernels.constants import SphConstants, wrap_position

wp.set_module_options({"enable_backward": False})


@wp.kernel
def move_walls(
    consts: SphConstants,
    ids: wp.array[int],
    x_initial: wp.array[wp.vec3],
    body: wp.array[int],
    rotation: wp.array[wp.mat33],
    displacement: wp.array[wp.vec3],
    velocity: wp.array[wp.vec3],
    omega: wp.array[wp.vec3],
    centre: wp.array[wp.vec3],
    x_out: wp.array[wp.vec3],
    v_out: wp.array[wp.vec3],
):
    """For boundary particle b of moving body k (``body[b - n_fluid] = k >= 0``), with x0 its initial position:
    x = c + R (x0 - c) + d (wrapped along periodic axes) and v = v_lin + omega x R (x0 - c) [m, m/s]."""
    i = wp.tid()
    pid = ids[i]
    if pid < consts.n_fluid:
        return
    b = pid - consts.n_fluid
    k = body[b]
    if k < 0:
        return
    arm = rotation[k] * (x_initial[b] - centre[k])
    x_out[i] = wrap_position(consts, centre[k] + arm + displacement[k])
    v_out[i] = velocity[k] + wp.cross(omega[k], arm)
