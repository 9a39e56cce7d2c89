"""Probes evaluated where the particles are (``warp_sph.probes``): one pass over the fluid particles per sample.

A probe sample used to copy every particle to the host; at SPHERIC Test 2's 1 kHz and millions of particles that
copy, not the step, set the run's pace. Here each fluid particle adds itself to the few sample points it reaches,
and the host reads back only the sums:

    height lines    the volume fraction sum_j V_j W(x_s - x_j) at points x_s every ``ds`` up a vertical line
                    (the free-surface probe), V_j = m / rho_j
    pressure points sum_j V_j W(x_s - x_j) and sum_j V_j p_j W(x_s - x_j) at each read point of a pressure probe
                    (Shepard's interpolation, finished on the host)
    fluid totals    the number of fluid particles, the largest coordinate along each axis, the largest v.v, and
                    (with a kinetic-energy probe) each particle's v.v (float64) for the kinetic energy's sum

The point sums are int64 fixed-point sums (like DFSPH's density sum), so they are the same in any order: on a
GPU, on the CPU, and over the gathered particles of a decomposed run, bit for bit. A particle tests each line's
distance, then each pressure probe's reach (a sphere around its read points), before it loops over points.
"""

import warp as wp
from warp_sph.kernels.smoothing import KernelParams, kernel_w

# Fixed points of the sums: 2^-40 of a volume fraction (sums up to 8e6) and 2^-20 Pa of a fraction-weighted
# pressure (sums up to 8e12 Pa); a float32 term's own rounding is 2^-24 of it, far above either step.
FRACTION_SCALE = wp.constant(wp.float64(2.0**40))
PRESSURE_SCALE = wp.constant(wp.float64(2.0**20))
# Pressures beyond +-1e12 Pa (a run that is blowing up, which its checks stop) are clamped so the sum cannot
# overflow.
PRESSURE_CLAMP = wp.constant(1.0e12)


@wp.struct
class ProbeTables:
    """The sample points of a scene's height and pressure probes, built once by ``warp_sph.probes``.

    Attributes:
        kernel: The scene's smoothing kernel.
        mass: Particle mass m [kg] (per metre of depth in 2D).
        n_fluid: Ids below this are fluid.
        up: The up axis (0, 1, 2).
        ds: Spacing of a height line's samples [m].
        line_foot: (n_lines,) vec3: each height line's horizontal position, with the floor's height on ``up`` [m].
        line_first: (n_lines,) int: the line's first row in the sums (sample s is row first + s, at floor + s ds).
        line_count: (n_lines,) int: the line's number of samples.
        group_centre: (n_groups,) vec3: centre of each pressure probe's read points [m].
        group_reach: (n_groups,) float: radius around the centre holding every particle that reaches one [m].
        group_first: (n_groups,) int: the probe's first read point in ``points``.
        group_count: (n_groups,) int: its number of read points.
        points: (n_points,) vec3: the pressure probes' read points [m]; point k's sums are row ``point_row + k``.
        point_row: The first row of the pressure points in the sums (after every height sample).
        energy: 1 where a kinetic-energy probe needs each particle's v.v in ``ProbeSums.v2``, 0 to skip it.
    """

    kernel: KernelParams
    mass: float
    n_fluid: int
    up: int
    ds: float
    line_foot: wp.array[wp.vec3]
    line_first: wp.array[int]
    line_count: wp.array[int]
    group_centre: wp.array[wp.vec3]
    group_reach: wp.array[float]
    group_first: wp.array[int]
    group_count: wp.array[int]
    points: wp.array[wp.vec3]
    point_row: int
    energy: int


@wp.struct
class ProbeSums:
    """What one sample adds up (zeroed before each).

    Attributes:
        sums: (rows, 2) int64: per sample point, sum V W in units of 2^-40, sum V W p in units of 2^-20 Pa.
        front: (3,) float: the largest fluid coordinate along x, y, z [m] (-inf where none).
        speed2: (1,) float64: the largest fluid v.v [m^2/s^2].
        count: (1,) int: fluid particles taking part.
        v2: (n,) float64: each particle's v.v [m^2/s^2] (0 for boundary particles), for the kinetic energy;
            written only with ``ProbeTables.energy`` (else it may hold one element).
    """

    sums: wp.array2d[wp.int64]
    front: wp.array[float]
    speed2: wp.array[wp.float64]
    count: wp.array[int]
    v2: wp.array[wp.float64]


@wp.func
def _add(out: ProbeSums, row: int, vol: float, p: float, d: wp.vec3, tables: ProbeTables, with_pressure: int):
    r = wp.length(d)
    if r < tables.kernel.support:
        vw = vol * kernel_w(tables.kernel, r)
        wp.atomic_add(out.sums, row, 0, wp.int64(wp.float64(vw) * FRACTION_SCALE))
        if with_pressure != 0:
            wp.atomic_add(out.sums, row, 1, wp.int64(wp.float64(vw * p) * PRESSURE_SCALE))


@wp.kernel
def sample_probes(
    tables: ProbeTables,
    x: wp.array[wp.vec3],
    v: wp.array[wp.vec3],
    rho: wp.array[float],
    p: wp.array[float],
    ids: wp.array[int],
    out: ProbeSums,
):
    """Adds particle i (state order; fluid only) to the sample points it reaches and to the fluid totals."""
    i = wp.tid()
    if ids[i] >= tables.n_fluid:
        if tables.energy != 0:
            out.v2[i] = wp.float64(0.0)
        return
    xi = x[i]
    vi = v[i]
    v2 = wp.float64(vi[0]) * wp.float64(vi[0]) + wp.float64(vi[1]) * wp.float64(vi[1])
    v2 = v2 + wp.float64(vi[2]) * wp.float64(vi[2])
    if tables.energy != 0:
        out.v2[i] = v2
    wp.atomic_max(out.speed2, 0, v2)
    wp.atomic_add(out.count, 0, 1)
    for a in range(3):
        wp.atomic_max(out.front, a, xi[a])
    vol = tables.mass / rho[i]
    pi = wp.clamp(p[i], -PRESSURE_CLAMP, PRESSURE_CLAMP)
    support = tables.kernel.support
    up = tables.up
    for k in range(tables.line_foot.shape[0]):
        foot = tables.line_foot[k]
        off = xi - foot
        z = off[up]
        off[up] = 0.0
        if wp.dot(off, off) < support * support:
            # The samples within one support of the particle's height above the floor.
            s0 = wp.max(0, int(wp.ceil((z - support) / tables.ds)))
            s1 = wp.min(tables.line_count[k] - 1, int(wp.floor((z + support) / tables.ds)))
            for s in range(s0, s1 + 1):
                d = off
                d[up] = z - float(s) * tables.ds
                _add(out, tables.line_first[k] + s, vol, pi, d, tables, 0)
    for g in range(tables.group_centre.shape[0]):
        if wp.length(xi - tables.group_centre[g]) < tables.group_reach[g]:
            first = tables.group_first[g]
            for k in range(first, first + tables.group_count[g]):
                _add(out, tables.point_row + k, vol, pi, xi - tables.points[k], tables, 1)
