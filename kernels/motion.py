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


# The motion types of ``BodyMotions.kind`` (the scene's ``motion.type``).
MOTION_TRANSLATE = wp.constant(0)
MOTION_SINUSOID = wp.constant(1)
MOTION_ROTATE = wp.constant(2)
MOTION_TABLE = wp.constant(3)


@wp.struct
class BodyMotions:
    """Every moving body's prescribed motion (k bodies), in float64 as the time is.

    Attributes:
        kind: (k,) int: ``MOTION_*``.
        start: (k,) time the motion starts [s]; before it the body stands at its initial placement.
        velocity: (k,) translate's velocity [m/s].
        axis: (k,) unit axis of a sinusoid's displacement or of a rotation.
        centre: (k,) centre of rotation [m].
        amplitude: (k,) sinusoid's amplitude [m].
        angular_frequency: (k,) sinusoid's 2 pi / period [rad/s].
        phase: (k,) sinusoid's phase [rad].
        rate: (k,) rotation's angular velocity [rad/s].
        first_row, rows: (k,) a table's first row in ``table_t``/``table_x`` and its row count.
        table_t: (rows in all,) the tables' times [s], increasing within each table.
        table_x: (rows in all,) the tables' displacements [m] (components past the scene's dimensions zero).
    """

    kind: wp.array[int]
    start: wp.array[wp.float64]
    velocity: wp.array[wp.vec3d]
    axis: wp.array[wp.vec3d]
    centre: wp.array[wp.vec3d]
    amplitude: wp.array[wp.float64]
    angular_frequency: wp.array[wp.float64]
    phase: wp.array[wp.float64]
    rate: wp.array[wp.float64]
    first_row: wp.array[int]
    rows: wp.array[int]
    table_t: wp.array[wp.float64]
    table_x: wp.array[wp.vec3d]


@wp.func
def _row_before(m: BodyMotions, first: int, t: wp.float64):
    """The last row at or before t of the table starting at ``first``, for table_t[first] <= t < its last time."""
    j = first
    while m.table_t[j + 1] <= t:
        j += 1
    return j


@wp.func
def _table_at(m: BodyMotions, k: int, t: wp.float64):
    """A table's displacement at t, linearly interpolated and held at its ends (numpy.interp)."""
    first, n = m.first_row[k], m.rows[k]
    if t <= m.table_t[first]:
        return m.table_x[first]
    if t >= m.table_t[first + n - 1]:
        return m.table_x[first + n - 1]
    j = _row_before(m, first, t)
    s = (t - m.table_t[j]) / (m.table_t[j + 1] - m.table_t[j])
    return m.table_x[j] + s * (m.table_x[j + 1] - m.table_x[j])


@wp.func
def _table_velocity(m: BodyMotions, k: int, t: wp.float64):
    """The slope of the row interval holding t (the last row at or before t); zero outside the table."""
    first, n = m.first_row[k], m.rows[k]
    out = wp.vec3d(wp.float64(0.0))
    if t >= m.table_t[first] and t < m.table_t[first + n - 1]:
        j = _row_before(m, first, t)
        out = (m.table_x[j + 1] - m.table_x[j]) / (m.table_t[j + 1] - m.table_t[j])
    return out


@wp.func
def _vec3(v: wp.vec3d):
    return wp.vec3(float(v[0]), float(v[1]), float(v[2]))


@wp.kernel
def place_bodies(
    m: BodyMotions,
    time: wp.array[wp.float64],
    slot: int,
    rotation_out: wp.array[wp.mat33],
    displacement_out: wp.array[wp.vec3],
    velocity_out: wp.array[wp.vec3],
    omega_out: wp.array[wp.vec3],
    centre_out: wp.array[wp.vec3],
    acceleration_out: wp.array[wp.vec3],
    centre_now_out: wp.array[wp.vec3],
):
    """Body k's placement at t = ``time[slot]`` [s] (the host's time, or the device clock's time after this step):
    rotation R, displacement d from the initial placement [m], linear velocity [m/s], angular velocity [rad/s],
    centre of rotation c [m], linear acceleration [m/s^2] and the centre's position now, c + d [m]
    (``move_walls`` then places the particles). Evaluated in float64 and stored in float32."""
    k = wp.tid()
    t = time[slot]
    zero = wp.vec3d(wp.float64(0.0))
    start = m.start[k]
    tau = wp.max(t - start, wp.float64(0.0))
    moving = t >= start
    u = m.axis[k]
    rot = wp.identity(n=3, dtype=wp.float64)
    disp, vel, omega, centre, acc = zero, zero, zero, zero, zero
    kind = m.kind[k]
    if kind == MOTION_TRANSLATE:
        disp = m.velocity[k] * tau
        if moving:
            vel = m.velocity[k]
    elif kind == MOTION_SINUSOID:
        w, a, ph = m.angular_frequency[k], m.amplitude[k], m.phase[k]
        disp = (a * (wp.sin(w * tau + ph) - wp.sin(ph))) * u  # from the initial placement
        if moving:
            vel = (a * w * wp.cos(w * tau + ph)) * u
            acc = (-a * w * w * wp.sin(w * tau + ph)) * u
    elif kind == MOTION_ROTATE:
        angle = m.rate[k] * tau
        kx = wp.skew(u)  # Rodrigues: R = I + sin(angle) K + (1 - cos(angle)) K^2
        rot = rot + wp.sin(angle) * kx + (wp.float64(1.0) - wp.cos(angle)) * (kx * kx)
        centre = m.centre[k]
        if moving:
            omega = m.rate[k] * u
    else:
        disp = _table_at(m, k, t) - _table_at(m, k, wp.float64(0.0))
        vel = _table_velocity(m, k, t)
    rotation_out[k] = wp.mat33(
        float(rot[0, 0]), float(rot[0, 1]), float(rot[0, 2]),
        float(rot[1, 0]), float(rot[1, 1]), float(rot[1, 2]),
        float(rot[2, 0]), float(rot[2, 1]), float(rot[2, 2]),
    )  # fmt: skip
    displacement_out[k] = _vec3(disp)
    velocity_out[k] = _vec3(vel)
    omega_out[k] = _vec3(omega)
    centre_out[k] = _vec3(centre)
    acceleration_out[k] = _vec3(acc)
    centre_now_out[k] = _vec3(centre + disp)
