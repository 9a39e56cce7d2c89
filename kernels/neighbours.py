"""Cell binning, record packing and the one neighbour loop that every pass over neighbours uses.

A pass over neighbours is a :class:`NeighbourPass`: three device functions and the structs they use,
    begin(i, consts, rec, inputs) -> Particle          i's own data and zeroed sums (``active`` False skips i)
    pair(q, j, a_j, r_ij, r2, consts, rec, inputs, outputs) -> Particle
                                                       one neighbour j with r2 = |r_ij|^2 < radius^2 (j == i
                                                       included); a_j = rec.x_rho[j], r_ij = x_i - x_j
    finish(i, q, consts, rec, inputs, outputs)         writes i's results
and the cut-off ``radius(consts, inputs)`` (default: the kernel support). :func:`neighbour_kernel` builds the
kernel that runs the loop (cell range, row ranges, nearest image, cut-off) around them, in two variants fixed
at compile time: the closed grid's plain clamped rows, and the periodic grid's wrapped rows and nearest
images. Kernels are cached by (pass, variant) and each is its own compiled module, so a scene compiles only
the passes it runs.

Particles are sorted by cell and reordered every step (:func:`bin_particles`, a counting sort by
:func:`scatter_to_cells` and :func:`order_in_cells`, then :func:`gather_records`), so a row of cells is one
contiguous index range. The search reaches ``reach[0]`` beyond the cut-off, so a pass may run on positions that
moved by up to that much since they were binned.
"""

import functools
from dataclasses import dataclass

import warp as wp
from warp_sph.kernels.constants import Records, SphConstants, pack_records, xyz
from warp_sph.kernels.grid import (
    CellGrid,
    any_fluid,
    cell_coord,
    min_image,
    query_range,
    query_range_closed,
    row_cells_closed,
    row_segment,
)
from warp_sph.kernels.smoothing import kernel_grad

wp.set_module_options({"enable_backward": False})

# Neighbour loops compile with CUDA's fast math (approximate division and square root, denormals flushed): a pair
# costs several divisions, and IEEE division is a multi-instruction sequence on the GPU. The CPU ignores the option,
# so CPU results do not change; GPU results stay within the CPU/GPU agreement bounds (benchmarks/agreement.py).
LOOP_OPTIONS = {"fast_math": True}


@wp.kernel
def bin_particles(
    grid: CellGrid,
    x: wp.array[wp.vec3],
    cell_out: wp.array[int],
    slot_out: wp.array[int],
    count_out: wp.array[int],
):
    """The cell of every particle, its arrival slot in that cell (in no fixed order: the atomic's), and the count
    per cell (``count_out`` zeroed before the launch; the cell table, which its scan in place then makes the cells'
    start indices)."""
    i = wp.tid()
    c = cell_coord(grid, x[i])
    cell = c[0] + grid.nx * (c[1] + grid.ny * c[2])
    cell_out[i] = cell
    slot_out[i] = wp.atomic_add(count_out, cell, 1)


@wp.kernel
def scatter_to_cells(cell: wp.array[int], slot: wp.array[int], cell_start: wp.array[int], members_out: wp.array[int]):
    """Every particle's index into its cell's range of ``members_out``, at its arrival slot."""
    i = wp.tid()
    members_out[cell_start[cell[i]] + slot[i]] = i


@wp.kernel
def order_in_cells(
    cell: wp.array[int],
    cell_start: wp.array[int],
    members: wp.array[int],
    ids: wp.array[int],
    by_id: int,
    n_fluid: int,
    perm_out: wp.array[int],
    fluid_cells_out: wp.array[wp.uint32],
):
    """Puts each particle at its rank within its cell: by id (``by_id`` 1), else by index, so the order no longer
    depends on the atomics' arrival order; with ids, sets the bit of every cell that holds fluid (ids below
    ``n_fluid``) in ``fluid_cells_out`` (zeroed before the launch). Fluid ids come before boundary ones, so a cell
    holds fluid if its first particle is fluid. A cell holds a few particles, so the rank is a plain count."""
    i = wp.tid()
    c = cell[i]
    s = cell_start[c]
    key = i
    if by_id != 0:
        key = ids[i]
    rank = int(0)
    for k in range(s, cell_start[c + 1]):
        j = members[k]
        key_j = j
        if by_id != 0:
            key_j = ids[j]
        if key_j < key:
            rank += 1
    perm_out[s + rank] = i
    if by_id != 0 and rank == 0 and key < n_fluid:
        wp.atomic_or(fluid_cells_out, c >> 5, wp.uint32(1) << wp.uint32(c & 31))


@wp.kernel
def gather_records(
    perm: wp.array[int],
    consts: SphConstants,
    x: wp.array[wp.vec3],
    v: wp.array[wp.vec3],
    rho: wp.array[float],
    ids: wp.array[int],
    x_rho_out: wp.array[wp.vec4],
    v_p_out: wp.array[wp.vec4],
    ids_out: wp.array[int],
):
    """Reorders the particles into cell order as packed records (see ``constants.pack_records``)."""
    i = wp.tid()
    k = perm[i]
    pid = ids[k]
    a, b = pack_records(consts, x[k], v[k], rho[k], pid < consts.n_fluid)
    x_rho_out[i] = a
    v_p_out[i] = b
    ids_out[i] = pid


@wp.kernel
def gather_vectors(
    perm: wp.array[int],
    a: wp.array[wp.vec3],
    b: wp.array[float],
    a_out: wp.array[wp.vec3],
    b_out: wp.array[float],
):
    """Reorders one vector and one scalar array into cell order (e.g. the Verlet scheme's previous v, rho)."""
    i = wp.tid()
    k = perm[i]
    a_out[i] = a[k]
    b_out[i] = b[k]


@wp.kernel
def unpack_records(
    x_rho: wp.array[wp.vec4],
    v_p: wp.array[wp.vec4],
    ids: wp.array[int],
    x_out: wp.array[wp.vec3],
    v_out: wp.array[wp.vec3],
    rho_out: wp.array[float],
    ids_out: wp.array[int],
):
    """Copies packed, cell-ordered records back into plain state arrays (same order)."""
    i = wp.tid()
    a = x_rho[i]
    x_out[i] = xyz(a)
    v_out[i] = xyz(v_p[i])
    rho_out[i] = wp.abs(a[3])
    ids_out[i] = ids[i]


@dataclass(frozen=True)
class NeighbourPass:
    """One pass over neighbours (see the module docstring for the functions' signatures).

    Attributes:
        name: Kernel name (variants get a suffix).
        inputs: ``wp.struct`` type of the arrays and values the pass reads besides the records.
        outputs: ``wp.struct`` type of the arrays it writes.
        begin: ``wp.func``; returns the pass's per-particle struct, which has ``x`` (wp.vec3) and ``active``.
        pair: ``wp.func``; returns the updated per-particle struct.
        finish: ``wp.func``; writes the outputs.
        radius: ``wp.func (consts, inputs) -> float``: the pair cut-off [m]; None: the kernel support.
        block_dim: Threads per block on the GPU (None: 256).
        boundary_sees_fluid_only: The pass's ``pair`` does nothing for a boundary particle i (negative record
            density) and a boundary neighbour j, so the loop skips, for boundary particles, the rows of cells
            that hold no fluid (closed grids; a wall particle away from the water then costs nearly nothing).
        gradient_pair: ``wp.func (q, j, g, consts, rec, inputs, outputs) -> Particle``, or None: ``pair``'s work
            where it needs of the pair only the kernel gradient g = grad W(r_ij) [1/m^(d+1)] and a boundary
            particle's neighbours are fluid. Over a :class:`NeighbourList` the loop then reads the gradient the
            list recorded instead of the neighbour's position (``pair`` must compute the same g and call it).
    """

    name: str
    inputs: type
    outputs: type
    begin: object
    pair: object
    finish: object
    radius: object = None
    block_dim: int | None = None
    boundary_sees_fluid_only: bool = False
    gradient_pair: object = None


@wp.func
def _candidate(grid: CellGrid, rec: Records, xi: wp.vec3, j: int):
    """Candidate j's record, r_ij = x_i - x_j and |r_ij|^2 on a grid without periodic axes."""
    aj = rec.x_rho[j]
    rij = xi - xyz(aj)
    return aj, rij, wp.dot(rij, rij)


@wp.func
def _candidate_periodic(grid: CellGrid, rec: Records, xi: wp.vec3, j: int):
    """:func:`_candidate` with r_ij to the nearest periodic image."""
    aj = rec.x_rho[j]
    rij = min_image(grid, xi - xyz(aj))
    return aj, rij, wp.dot(rij, rij)


@functools.cache
def neighbour_kernel(spec: NeighbourPass, periodic: bool, scan_ahead: bool = False):
    """The kernel ``(grid, cell_start, fluid_cells, reach, consts, rec, inputs, outputs)`` that runs ``spec``
    over every particle's neighbours; ``periodic`` selects the wrapped-grid variant at compile time (the closed
    variant, plain clamped rows and no image shift, is about 10 % faster on the GPU). ``scan_ahead`` (the GPU's
    loop): within a row, each thread reads on to its next neighbour before the pair, so that a warp's threads run
    their pairs together; on the CPU, where a thread runs alone, that loop measured 14 % slower (dam_break_3d).
    The pairs and their order are the same either way."""
    begin, pair, finish, radius = spec.begin, spec.pair, spec.finish, spec.radius
    support_cut = radius is None
    dry_skip = spec.boundary_sees_fluid_only and not periodic
    inputs_t, outputs_t = spec.inputs, spec.outputs
    segments = 2 if periodic else 1
    candidate = _candidate_periodic if periodic else _candidate

    def neighbour_loop(
        grid: CellGrid,
        cell_start: wp.array[int],
        fluid_cells: wp.array[wp.uint32],
        reach: wp.array[float],
        consts: SphConstants,
        rec: Records,
        inputs: inputs_t,
        outputs: outputs_t,
    ):
        i = wp.tid()
        q = begin(i, consts, rec, inputs)
        if q.active:
            xi = q.x
            dry = False
            if wp.static(dry_skip):
                dry = rec.x_rho[i][3] < 0.0
            if wp.static(support_cut):
                r_cut = consts.kernel.support
            else:
                r_cut = radius(consts, inputs)
            cut2 = r_cut * r_cut
            r_search = r_cut + reach[0]
            if wp.static(periodic):
                lo, hi = query_range(grid, xi, r_search)
            else:
                lo, hi = query_range_closed(grid, xi, r_search)
            for cz in range(lo[2], hi[2] + 1):
                for cy in range(lo[1], hi[1] + 1):
                    for seg in range(wp.static(segments)):
                        j0 = int(0)
                        j1 = int(0)
                        if wp.static(periodic):
                            j0, j1 = row_segment(grid, cell_start, xi, r_search, cy, cz, seg)
                        else:
                            c0, c1 = row_cells_closed(grid, xi, r_search, cy, cz)
                            if wp.static(dry_skip):
                                if dry and c1 > c0:
                                    if not any_fluid(fluid_cells, c0, c1):
                                        continue
                            j0 = cell_start[c0]
                            j1 = cell_start[c1]
                        if wp.static(scan_ahead):
                            j = j0
                            while j < j1:
                                aj, rij, r2 = candidate(grid, rec, xi, j)
                                # On to this thread's next neighbour in the row: lanes whose candidate is out of
                                # range would otherwise sit idle through the other lanes' pairs.
                                while r2 >= cut2 and j + 1 < j1:
                                    j += 1
                                    aj, rij, r2 = candidate(grid, rec, xi, j)
                                j += 1
                                if r2 >= cut2:
                                    continue
                                q = pair(q, j - 1, aj, rij, r2, consts, rec, inputs, outputs)
                        else:
                            for j in range(j0, j1):
                                aj, rij, r2 = candidate(grid, rec, xi, j)
                                # `continue` rather than `if r2 < cut2: q = pair(...)`: the latter makes Warp merge
                                # the whole per-particle struct after the branch on every candidate (30 % slower on
                                # the CPU, measured on dam_break_2d).
                                if r2 >= cut2:
                                    continue
                                q = pair(q, j, aj, rij, r2, consts, rec, inputs, outputs)
        finish(i, q, consts, rec, inputs, outputs)

    name = spec.name + ("_periodic" if periodic else "") + ("_ahead" if scan_ahead else "")
    return wp.kernel(neighbour_loop, name=name, module="unique", enable_backward=False, module_options=LOOP_OPTIONS)


def launch(spec: NeighbourPass, cells, reach, consts, rec, inputs, outputs, device):
    """Runs ``spec`` over every binned particle of the cell list ``cells`` (a :class:`warp_sph.cells.CellList`)."""
    kernel = neighbour_kernel(spec, bool(cells.grid.periodic), wp.get_device(device).is_cuda)
    wp.launch(
        kernel,
        cells.n_active,
        inputs=[cells.grid, cells.cell_start, cells.fluid_cells, reach, consts, rec, inputs],
        outputs=[outputs],
        device=device,
        block_dim=spec.block_dim or 256,
    )


# --- the neighbour listing (diagnostics and tests): the same loop, recording j ----------------------------


@wp.struct
class ListInputs:
    """Attributes: radius: the query radius [m]."""

    radius: float


@wp.struct
class ListOutputs:
    """Attributes: count: (n,) neighbours of each particle; index: (n, width) the first ``width`` of them
    (indices into the cell-ordered arrays)."""

    count: wp.array[int]
    index: wp.array2d[int]


@wp.struct
class ListParticle:
    x: wp.vec3
    active: bool
    i: int
    wall: bool
    n: int


@wp.func
def _list_radius(consts: SphConstants, inputs: ListInputs):
    return inputs.radius


@wp.func
def _list_begin(i: int, consts: SphConstants, rec: Records, inputs: ListInputs):
    q = ListParticle()
    a = rec.x_rho[i]
    q.x = xyz(a)
    q.active = True
    q.i = i
    q.wall = a[3] < 0.0
    q.n = 0
    return q


@wp.func
def _list_pair(
    q: ListParticle,
    j: int,
    aj: wp.vec4,
    rij: wp.vec3,
    r2: float,
    consts: SphConstants,
    rec: Records,
    inputs: ListInputs,
    outputs: ListOutputs,
):
    out = q
    if j != q.i:
        if q.n < outputs.index.shape[1]:
            outputs.index[q.i, q.n] = j  # each thread owns its row
        out.n = q.n + 1
    return out


@wp.func
def _list_finish(i: int, q: ListParticle, consts: SphConstants, rec: Records, inputs: ListInputs, outputs: ListOutputs):
    outputs.count[i] = q.n


LIST_NEIGHBOURS = NeighbourPass(
    "list_neighbours", ListInputs, ListOutputs, _list_begin, _list_pair, _list_finish, radius=_list_radius
)


# --- neighbour lists: the loop's neighbours recorded once, for a scheme that passes over them many times -------


@wp.struct
class NeighbourList:
    """Attributes:
    count: (n,) neighbours of each particle within the list's radius, itself included (cell order).
    index: (n * width,) their indices into the cell-ordered arrays, in the cell loop's order: particle i's k-th
        neighbour at ``i * stride_i + k * stride_k``. Row by row on the CPU (a thread walks its own row), column
        by column on the GPU (a warp's threads read neighbouring words): measured on the CPU, the columns made a
        listed pass 2x slower.
    g: (n * width,) the kernel gradient grad W(r_ij) [1/m^(d+1)] of each listed pair at the records' positions,
        laid out as ``index`` (a pass with a ``gradient_pair`` reads it: on the CPU that halves a pair's cost).
    most: (1,) the largest count (atomic max): above ``width`` the list overflowed and must be built wider.
    width: Neighbours a particle can hold.
    stride_i, stride_k: The layout (see ``index``).
    """

    count: wp.array[int]
    index: wp.array[int]
    g: wp.array[wp.vec3]
    most: wp.array[int]
    width: int
    stride_i: int
    stride_k: int


@wp.func
def _record_pair(
    q: ListParticle,
    j: int,
    aj: wp.vec4,
    rij: wp.vec3,
    r2: float,
    consts: SphConstants,
    rec: Records,
    inputs: ListInputs,
    outputs: NeighbourList,
):
    out = q
    if q.wall and aj[3] < 0.0:
        return out  # a boundary particle lists its fluid neighbours only
    if q.n < outputs.width:
        at = q.i * outputs.stride_i + q.n * outputs.stride_k  # each thread owns its particle's slots
        outputs.index[at] = j
        outputs.g[at] = kernel_grad(consts.kernel, rij, wp.sqrt(r2))  # as the passes' pair computes it
    out.n = q.n + 1
    return out


@wp.func
def _record_finish(
    i: int, q: ListParticle, consts: SphConstants, rec: Records, inputs: ListInputs, outputs: NeighbourList
):
    outputs.count[i] = q.n
    wp.atomic_max(outputs.most, 0, q.n)


# Records every particle's neighbours within inputs.radius, itself included, in the order the cell loop meets
# them, a boundary particle's fluid neighbours only: a pass run over the list (listed_kernel) then sums its pairs
# in the same order as over the cells, so its results are the same to the bit, if its pair does nothing for a
# boundary particle and a boundary neighbour (``boundary_sees_fluid_only``'s contract; every DFSPH pass keeps
# it). A wall away from the water then lists nothing and costs a pass nearly nothing.
RECORD_NEIGHBOURS = NeighbourPass(
    "record_neighbours",
    ListInputs,
    NeighbourList,
    _list_begin,
    _record_pair,
    _record_finish,
    radius=_list_radius,
    boundary_sees_fluid_only=True,
)


@wp.kernel
def list_fits(most: wp.array[int], width: int, fits_out: wp.array[int]):
    """One thread, after RECORD_NEIGHBOURS: 1 if every particle's neighbours fitted in the list's ``width``, else 0
    (a captured step then skips its passes, and the host builds the list wider: ``warp_sph.clock``)."""
    fits_out[0] = int(most[0] <= width)


def list_strides(device, n: int, width: int) -> tuple:
    """``(stride_i, stride_k)`` of a :class:`NeighbourList` of ``n`` particles and ``width`` on ``device``: column by
    column on the GPU, row by row elsewhere. The loops read the strides at run time (on the CPU a 3D solve step
    measured 108 against 95 ms with a compile-time row stride, within the run-to-run noise)."""
    return (1, n) if wp.get_device(device).is_cuda else (width, 1)


@functools.cache
def listed_kernel(spec: NeighbourPass, periodic: bool):
    """The kernel ``(grid, neighbours, consts, rec, inputs, outputs)`` that runs ``spec`` over the neighbours a
    :class:`NeighbourList` holds (built by RECORD_NEIGHBOURS with a radius no smaller than the pass's cut-off,
    from the same records; the pass must keep ``boundary_sees_fluid_only``'s contract): no cell ranges and no
    candidates beyond the cut-off, so a pass costs its pairs alone. ``periodic`` adds the nearest image, as in
    :func:`neighbour_kernel`. A pass with a ``gradient_pair`` (cut-off: the support, the list's radius) reads
    each pair's recorded kernel gradient instead of the neighbour's position."""
    begin, pair, finish, radius = spec.begin, spec.pair, spec.finish, spec.radius
    gradient_pair = spec.gradient_pair
    by_gradient = gradient_pair is not None
    support_cut = radius is None
    if by_gradient and not support_cut:
        raise ValueError(f"{spec.name}: a gradient_pair pass reads the list's pairs, so its cut-off is the support")
    inputs_t, outputs_t = spec.inputs, spec.outputs
    candidate = _candidate_periodic if periodic else _candidate

    def listed_loop(
        grid: CellGrid,
        neighbours: NeighbourList,
        consts: SphConstants,
        rec: Records,
        inputs: inputs_t,
        outputs: outputs_t,
    ):
        i = wp.tid()
        q = begin(i, consts, rec, inputs)
        if wp.static(by_gradient):
            if q.active:
                at = i * neighbours.stride_i
                for _k in range(wp.min(neighbours.count[i], neighbours.width)):
                    q = gradient_pair(q, neighbours.index[at], neighbours.g[at], consts, rec, inputs, outputs)
                    at += neighbours.stride_k
        elif q.active:
            xi = q.x
            if wp.static(support_cut):
                r_cut = consts.kernel.support
            else:
                r_cut = radius(consts, inputs)
            cut2 = r_cut * r_cut
            at = i * neighbours.stride_i
            for _k in range(wp.min(neighbours.count[i], neighbours.width)):
                j = neighbours.index[at]
                at += neighbours.stride_k
                aj, rij, r2 = candidate(grid, rec, xi, j)
                if r2 >= cut2:
                    continue
                q = pair(q, j, aj, rij, r2, consts, rec, inputs, outputs)
        finish(i, q, consts, rec, inputs, outputs)

    name = spec.name + "_listed" + ("_periodic" if periodic else "")
    return wp.kernel(listed_loop, name=name, module="unique", enable_backward=False, module_options=LOOP_OPTIONS)


def launch_listed(spec: NeighbourPass, cells, neighbours, consts, rec, inputs, outputs, device):
    """Runs ``spec`` over every binned particle of ``cells`` by the :class:`NeighbourList` ``neighbours``."""
    kernel = listed_kernel(spec, bool(cells.grid.periodic))
    wp.launch(
        kernel,
        cells.n_active,
        inputs=[cells.grid, neighbours, consts, rec, inputs],
        outputs=[outputs],
        device=device,
        block_dim=spec.block_dim or 256,
    )
