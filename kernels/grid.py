"""The cell grid of the neighbour search: cell coordinates, search ranges and periodic images.

Device functions only (no kernels of its own, so it adds no compiled module): the kernels in
:mod:`warp_sph.kernels.wcsph` inline them. Particles are sorted by the cell index
``cx + nx (cy + ny cz)``, so each row of cells along x is one contiguous index range.
"""

import warp as wp


@wp.struct
class CellGrid:
    """A dense grid of cells over the bounding box of every particle the run can have.

    Along a periodic axis the grid spans exactly one period, its cells wrap around, and distances are
    taken to the nearest periodic image.

    Attributes:
        origin: Lower corner [m] of the whole domain's grid (a rank's grid is a part of it, see ``first``).
        width: Cell width per axis [m].
        inv_width: 1 / cell width per axis [1/m].
        period: Length of each periodic axis [m]; 0 for the others.
        periodic: 1 if any axis is periodic.
        segments: Index ranges per row of cells: 2 if x is periodic (a row may wrap around), else 1.
        nx: Cells along x.
        ny: Cells along y.
        nz: Cells along z (1 in 2D).
        first: Index of this grid's first cell in the whole grid, per axis (0 unless it is a rank's part):
            cell coordinates are taken from the whole grid's origin, so every rank bins and trims exactly as
            one rank does.
    """

    origin: wp.vec3
    width: wp.vec3
    inv_width: wp.vec3
    period: wp.vec3
    periodic: int
    segments: int
    nx: int
    ny: int
    nz: int
    first: wp.vec3i


@wp.func
def wrap_cell(c: int, n: int, periodic: bool):
    """A cell index wrapped (periodic axis) or clamped (others) into [0, n)."""
    if periodic:
        return ((c % n) + n) % n
    return wp.clamp(c, 0, n - 1)


@wp.func
def raw_cell(g: CellGrid, a: int, x: float):
    return int(wp.floor((x - g.origin[a]) * g.inv_width[a])) - g.first[a]


@wp.func
def cell_coord(g: CellGrid, x: wp.vec3):
    """Integer cell coordinates of x, wrapped along periodic axes and clamped along the others."""
    return wp.vec3i(
        wrap_cell(raw_cell(g, 0, x[0]), g.nx, g.period[0] > 0.0),
        wrap_cell(raw_cell(g, 1, x[1]), g.ny, g.period[1] > 0.0),
        wrap_cell(raw_cell(g, 2, x[2]), g.nz, g.period[2] > 0.0),
    )


@wp.func
def axis_range(origin: float, inv_width: float, n: int, period: float, x: float, r: float, first: int):
    """First and last cell layer within x +- r along one axis: unwrapped (at most one period wide) on a
    periodic axis, clamped on the others."""
    c0 = int(wp.floor((x - r - origin) * inv_width)) - first
    c1 = int(wp.floor((x + r - origin) * inv_width)) - first
    if period > 0.0:
        return c0, wp.min(c1, c0 + n - 1)
    return wp.clamp(c0, 0, n - 1), wp.clamp(c1, 0, n - 1)


@wp.func
def query_range(g: CellGrid, xi: wp.vec3, r: float):
    """Cell layers (lo, hi) to search around xi."""
    y0, y1 = axis_range(g.origin[1], g.inv_width[1], g.ny, g.period[1], xi[1], r, g.first[1])
    z0, z1 = axis_range(g.origin[2], g.inv_width[2], g.nz, g.period[2], xi[2], r, g.first[2])
    return wp.vec3i(0, y0, z0), wp.vec3i(0, y1, z1)


@wp.func
def min_image(g: CellGrid, r: wp.vec3):
    """The separation vector to the nearest periodic image."""
    if g.periodic == 0:
        return r
    out = r
    for a in range(3):
        if g.period[a] > 0.0:
            out[a] = r[a] - g.period[a] * wp.round(r[a] / g.period[a])
    return out


@wp.func
def slab_distance(origin: float, width: float, period: float, c: int, n: int, x: float, first: int):
    """Distance from x to cell layer c of n along one axis (0 inside). On a non-periodic axis the first and
    last layers reach to infinity, since particles beyond the grid are clamped into them."""
    lo = origin + float(c + first) * width
    hi = lo + width
    if period == 0.0:
        if c == 0:
            lo = -1.0e30
        if c == n - 1:
            hi = 1.0e30
    return wp.max(0.0, wp.max(lo - x, x - hi))


@wp.func
def row_segment(g: CellGrid, cell_start: wp.array[int], xi: wp.vec3, radius: float, cy: int, cz: int, seg: int):
    """Index range ``seg`` (0 or 1) of the sorted particles in row (cy, cz) that may lie within ``radius``.

    Only the cells along x that the sphere reaches at the row's nearest y and z are taken, so rows at the
    edge of the sphere give short ranges and rows beyond it none. Along a periodic x the run of cells may
    wrap around, giving a second segment; otherwise segment 1 is empty.
    """
    dy = slab_distance(g.origin[1], g.width[1], g.period[1], cy, g.ny, xi[1], g.first[1])
    dz = slab_distance(g.origin[2], g.width[2], g.period[2], cz, g.nz, xi[2], g.first[2])
    rem = radius * radius - dy * dy - dz * dz
    if rem < 0.0:
        return 0, 0
    ext = wp.sqrt(rem)
    x0 = int(wp.floor((xi[0] - ext - g.origin[0]) * g.inv_width[0])) - g.first[0]
    x1 = int(wp.floor((xi[0] + ext - g.origin[0]) * g.inv_width[0])) - g.first[0]
    nx = g.nx
    if g.period[0] > 0.0:
        x1 = wp.min(x1, x0 + nx - 1)
        if x0 < 0:
            if seg == 0:
                x0 = x0 + nx
                x1 = nx - 1
            else:
                x0 = 0
        elif x1 >= nx:
            if seg == 0:
                x1 = nx - 1
            else:
                x0 = 0
                x1 = x1 - nx
        elif seg == 1:
            return 0, 0
    else:
        if seg == 1:
            return 0, 0
        x0 = wp.clamp(x0, 0, nx - 1)
        x1 = wp.clamp(x1, 0, nx - 1)
    row = (wrap_cell(cz, g.nz, g.period[2] > 0.0) * g.ny + wrap_cell(cy, g.ny, g.period[1] > 0.0)) * nx
    return cell_start[row + x0], cell_start[row + x1 + 1]


@wp.func
def query_range_closed(g: CellGrid, xi: wp.vec3, r: float):
    """:func:`query_range` for a grid without periodic axes (the hot path of most scenes)."""
    c0 = cell_coord(g, xi - wp.vec3(r))
    c1 = cell_coord(g, xi + wp.vec3(r))
    return c0, c1


@wp.func
def row_cells_closed(g: CellGrid, xi: wp.vec3, radius: float, cy: int, cz: int):
    """The cells [c0, c1) of row (cy, cz) within ``radius`` of ``xi`` on a grid without periodic axes (one
    range per row, no wrap-around); (0, 0) if the row is out of reach."""
    dy = slab_distance(g.origin[1], g.width[1], 0.0, cy, g.ny, xi[1], g.first[1])
    dz = slab_distance(g.origin[2], g.width[2], 0.0, cz, g.nz, xi[2], g.first[2])
    rem = radius * radius - dy * dy - dz * dz
    if rem < 0.0:
        return 0, 0
    ext = wp.sqrt(rem)
    x0 = wp.clamp(int(wp.floor((xi[0] - ext - g.origin[0]) * g.inv_width[0])) - g.first[0], 0, g.nx - 1)
    x1 = wp.clamp(int(wp.floor((xi[0] + ext - g.origin[0]) * g.inv_width[0])) - g.first[0], 0, g.nx - 1)
    row = (cz * g.ny + cy) * g.nx
    return row + x0, row + x1 + 1


@wp.func
def any_fluid(fluid_cells: wp.array[wp.uint32], c0: int, c1: int):
    """Whether any of the cells [c0, c1) (c1 > c0) holds fluid, by the bit per cell of ``fluid_cells`` (cell c is
    bit c % 32 of word c / 32; the array holds one word beyond the last cell's). Two words hold the row's bits
    (a row spans at most 2 k + 2 cells); a longer run of cells counts as wet (it is not skipped)."""
    n = c1 - c0
    if n > 32:
        return True
    w = c0 >> 5
    window = (wp.uint64(fluid_cells[w]) | (wp.uint64(fluid_cells[w + 1]) << wp.uint64(32))) >> wp.uint64(c0 & 31)
    return (window & ((wp.uint64(1) << wp.uint64(n)) - wp.uint64(1))) != wp.uint64(0)


@wp.func
def row_range_closed(g: CellGrid, cell_start: wp.array[int], xi: wp.vec3, radius: float, cy: int, cz: int):
    """:func:`row_segment` for a grid without periodic axes: one range per row, no wrap-around."""
    c0, c1 = row_cells_closed(g, xi, radius, cy, cz)
    return cell_start[c0], cell_start[c1]
