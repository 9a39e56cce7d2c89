"""The neighbour structure: particles sorted by the cell of a dense grid, with one start index per cell.

Cells are support/k wide, so a particle's neighbours lie in a block of (2k + 1)^d cells whose rows are
contiguous index ranges after the sort. k is the first of the device's choices (:data:`CELLS_PER_SUPPORT`) whose
table stays within the device's cells per particle (:data:`CELLS_PER_PARTICLE`). Finer cells mean fewer
candidates per neighbour but more rows to walk and a larger table. On the CPU the rows cost more than the
candidates they save, so k = 2 there, within two cells per particle (measured on one core, support/2 against
support/3 cells: SPHERIC Test 2 at h = 2 dp 1.17-1.22x, the hydrostatic tank 1.07x, Taylor-Green 1.02x). The GPU
tries k = 4 first, within four cells per particle: on an H200, SPHERIC Test 2 at h = 2 dp ran 7.67 against
9.45 ms a step on support/3 cells, at 115 against 107 B/particle (benchmarks/README.md). Scenes whose domain is
large for their particle count get coarser cells by the table's bound either way. The grid covers the domain
and every boundary particle; fluid that leaves the domain is removed (and counted), so no particle outlives the
grid.
"""

import math

import numpy as np
import warp as wp

from warp_sph.kernels import neighbours as kn
from warp_sph.kernels.grid import CellGrid

# Cells per particle allowed before a coarser grid is chosen, by device kind (module docstring), and before the
# domain is refused as too empty.
CELLS_PER_PARTICLE = {"cpu": 2, "cuda": 4}
_MAX_CELLS_PER_PARTICLE = 32
# The cells per support tried, finest first, by device kind (module docstring).
CELLS_PER_SUPPORT = {"cpu": (2, 1), "cuda": (4, 3, 2, 1)}


def device_kind(device) -> str:
    """``"cuda"`` or ``"cpu"``: the key of a per-device-kind setting (here and ``dfsph.LIST_DEVICES``)."""
    return "cuda" if wp.get_device(device).is_cuda else "cpu"


def cell_choices(device) -> tuple:
    """The cells per support radius tried on ``device`` (a Warp device or its name), finest first."""
    return CELLS_PER_SUPPORT[device_kind(device)]


def cell_budget(device) -> int:
    """The cells per particle a grid on ``device`` may take before a coarser one is chosen."""
    return CELLS_PER_PARTICLE[device_kind(device)]


class CellList:
    """Counting-sort cell list on the device; allocated once, rebuilt by :meth:`build` without allocating.

    Args:
        lower: Lower corner of every position a particle may take (3-vector) [m].
        upper: Upper corner [m].
        support: Kernel support radius [m].
        n: Number of particles.
        dimensions: 2 or 3 (in 2D the grid is one cell thick in z).
        device: Warp device.
        period: Period per axis (3-vector) [m], 0 for a non-periodic axis; a periodic axis's grid starts at
            ``lower`` and spans one period.
        cells_per_support: Force k (1 to 4) instead of choosing it by the memory budget (tests use this to
            run the neighbour loop on every grid it can get).
        choices: The k to try, finest first (default: ``cell_choices(device)``); a decomposed run builds its
            whole-domain grid on the host with the ranks' device's choices and budget.
        cells_per_particle: The table's bound that picks k (default: ``cell_budget(device)``).
        align: ``(k, origin)`` of a whole grid (its ``cells_per_support`` and ``origin``) that this one is a part
            of (a rank's slab of a decomposed run): the same cells, taken from the same origin.

    Attributes:
        grid: The :class:`~warp_sph.kernels.grid.CellGrid` passed to the kernels.
        cell_start: ``wp.array[int]`` of n_cells + 1 exclusive prefix counts: cell c holds the sorted
            particles ``[cell_start[c], cell_start[c + 1])``.
        perm: ``wp.array[int]`` of n: sorted position -> index in the binned arrays.
        fluid_cells: ``wp.array[wp.uint32]``: bit c % 32 of word c / 32 is set where cell c holds fluid (all set
            after a build without ids).
        n_cells: Number of cells.
        cells_per_support: k.
    """

    def __init__(
        self,
        lower,
        upper,
        support,
        n,
        dimensions,
        device,
        period=None,
        cells_per_support=None,
        align=None,
        choices=None,
        cells_per_particle=None,
    ):
        period = np.zeros(3) if period is None else np.asarray(period, dtype=np.float64)
        periodic = period > 0.0
        # A periodic axis spans exactly one period from `lower`; the others get a margin of one support.
        lower = np.where(periodic, np.asarray(lower, dtype=np.float64), np.asarray(lower, dtype=np.float64) - support)
        upper = np.where(periodic, lower + period, np.asarray(upper, dtype=np.float64) + support)
        first = np.zeros(3, dtype=np.int64)
        if align is not None:
            # A part of another grid (a rank's slab): its cell size, its origin and planes along the closed axes.
            cells_per_support, whole = int(align[0]), np.asarray(align[1], dtype=np.float64)
            width = support / cells_per_support
            first = np.where(periodic, 0, np.floor((lower - whole) / width)).astype(np.int64)
            lower = np.where(periodic, lower, whole + first * width)
        span = upper - lower
        per_particle = cell_budget(device) if cells_per_particle is None else cells_per_particle
        budget = max(per_particle * n, 4096)
        if cells_per_support is not None:
            choices = (int(cells_per_support),)
        for k in cell_choices(device) if choices is None else choices:
            width = support / k
            dims = [
                max(1, math.floor(span[a] / width)) if periodic[a] else max(1, math.ceil(span[a] / width))
                for a in range(3)
            ]
            if dimensions == 2:
                dims[2] = 1
            if math.prod(dims) <= budget:
                break
        for a in np.flatnonzero(periodic):
            if dims[a] < 2 * k + 1:
                raise ValueError(
                    f"periodic axis {'xyz'[a]}: the period {period[a]:g} m must be at least "
                    f"{(2 * k + 1) * width:g} m (2.5 kernel support radii) so a particle meets each image once"
                )
        n_cells = math.prod(dims)
        if n_cells > max(_MAX_CELLS_PER_PARTICLE * n, 1 << 20):
            raise ValueError(
                f"the domain needs {n_cells} cells of one support radius ({support:g} m) for {n} particles; "
                "shrink `domain` to the region the fluid can reach"
            )
        self.device = device
        self.n = n
        self.n_active = n  # particles binned by build (the first n_active)
        self.n_cells = n_cells
        self.cells_per_support = k
        g = CellGrid()
        origin = lower.copy() if align is None else np.where(periodic, lower, whole)
        widths = np.where(periodic, span / np.maximum(dims, 1), width)
        if dimensions == 2:
            origin[2] = -0.5 * width
            widths[2] = width
            first[2] = 0
        g.origin = wp.vec3(*origin.tolist())
        g.first = wp.vec3i(*first.tolist())
        g.width = wp.vec3(*widths.tolist())
        g.inv_width = wp.vec3(*(1.0 / widths).tolist())
        g.period = wp.vec3(*np.where(periodic, period, 0.0).tolist())
        g.periodic = int(periodic.any())
        g.segments = 2 if periodic[0] else 1
        g.nx, g.ny, g.nz = (int(d) for d in dims)
        self.grid = g
        # The counting sort's four arrays of n ints (each particle's cell, its arrival slot, the permutation, the
        # cell's members in arrival order) in one allocation, so that after a build, once the permutation has been
        # read, the 16 bytes per particle can be lent out (:meth:`scratch`).
        self._sort_buffer = wp.zeros(4 * max(n, 1), dtype=int, device=device)
        self._cell = self._sort_buffer[:n]
        self._slot = self._sort_buffer[n : 2 * n]
        self._members = self._sort_buffer[3 * n : 4 * n]
        # The count per cell, scanned in place into each cell's start index.
        self.cell_start = wp.zeros(n_cells + 1, dtype=int, device=device)
        # One bit per cell, set where the cell holds fluid, for the dry-row skip (a thirty-second of a count table).
        # One word beyond the last cell's, so that a row's bits are always two whole words (``grid.any_fluid``).
        self.fluid_cells = wp.zeros((n_cells + 31) // 32 + 1, dtype=wp.uint32, device=device)
        # The prefix scans' temporary storage, held here so that a build allocates nothing: a scan that allocated
        # its own could not run inside a CUDA graph's conditional body (the device clock's captured step loop).
        scan_bytes = wp.utils.array_scan_temp_storage_size(n_cells + 1, int, device)
        self._scan_temp = wp.empty(max(scan_bytes, 1), dtype=wp.uint8, device=device)
        self.perm = self._sort_buffer[2 * n : 3 * n]
        self.origin = origin  # the whole grid's lower corner [m], which a rank's grid aligns to (``align``)

    def build(self, positions: wp.array, ids: wp.array = None, n_fluid: int = None):
        """Bins the first ``n_active`` of ``positions`` (n,) and sorts them by cell (stable, so deterministic).

        With ``ids`` (n,) and ``n_fluid``, the particles of a cell are in id order (whatever order they came
        in, so a run's sums do not depend on its history, and the ranks of a decomposed run sum exactly as one
        rank does), and the cells holding fluid (ids below n_fluid) are marked, so passes whose
        boundary particles see only fluid skip dry rows. Without them, a cell keeps the order of ``positions``
        and every particle counts as fluid (nothing is skipped).
        """
        # A counting sort: count per cell (each particle's arrival slot from the atomic), scan, scatter, then
        # each particle placed at its rank within its cell. Its result is the stable sort by cell of the particles
        # in id order (or in index order), which two radix sorts gave before it; on an H200 it took SPHERIC Test 2's
        # sort from 1.01 to 0.53 ms at 4.9 M particles (benchmarks/README.md).
        n, dev = self.n_active, self.device
        self.cell_start.zero_()
        wp.launch(
            kn.bin_particles,
            n,
            inputs=[self.grid, positions],
            outputs=[self._cell, self._slot, self.cell_start],
            device=dev,
        )
        wp.utils.array_scan(self.cell_start, self.cell_start, inclusive=False, temp_storage=self._scan_temp)
        wp.launch(
            kn.scatter_to_cells,
            n,
            inputs=[self._cell, self._slot, self.cell_start],
            outputs=[self._members],
            device=dev,
        )
        by_id = ids is not None
        self.fluid_cells.zero_()
        wp.launch(
            kn.order_in_cells,
            n,
            inputs=[
                self._cell,
                self.cell_start,
                self._members,
                ids if by_id else self._slot,  # with by_id 0 the kernel reads no id: any int array will do
                int(by_id),
                int(n_fluid or 0),
            ],
            outputs=[self.perm, self.fluid_cells],
            device=dev,
        )
        if not by_id:  # every particle counts as fluid: nothing is skipped
            self.fluid_cells.fill_(0xFFFFFFFF)

    def scratch(self, dtype, length: int, offset: int = 0) -> wp.array:
        """A ``length``-element array of ``dtype`` over the sort buffer, from byte ``offset`` (16 n bytes in
        all). Valid between the gather that reads :attr:`perm` after a :meth:`build` and the next build, which
        overwrites it: a scheme keeps per-step rates there instead of in memory of their own."""
        return view(self._sort_buffer, dtype, length, offset)

    @property
    def nbytes(self) -> int:
        """Device memory held [bytes]."""
        return 4 * (4 * self.n + self.n_cells + 1 + self.fluid_cells.shape[0])


def view(base: wp.array, dtype, length: int, offset: int = 0) -> wp.array:
    """``length`` elements of ``dtype`` over the memory of ``base`` from byte ``offset`` (no copy, no ownership:
    valid while ``base`` lives and its contents are not needed)."""
    size = wp.types.type_size_in_bytes(dtype) * length
    if offset + size > base.capacity:
        raise ValueError(f"a view of {offset + size} bytes exceeds the {base.capacity} bytes of its base array")
    return wp.array(ptr=base.ptr + offset, dtype=dtype, shape=(length,), device=base.device)


def list_neighbours(cells: CellList, x: wp.array, radius: float, width: int = 128):
    """Neighbours within ``radius`` of every particle, by the neighbour loop every pass runs.

    Args:
        cells: A cell list built from these positions.
        x: (n,) vec3 positions in the cell list's sorted order [m].
        radius: Query radius [m].
        width: Neighbour indices kept per particle.

    Returns:
        ``(count, index)``: (n,) neighbour counts (self excluded) and (n, width) indices into the sorted order
        (-1 past the count).
    """
    from warp_sph.kernels import constants as kc

    n, device = cells.n, cells.device
    x_np = x.numpy()
    rec = kc.Records()
    rec.x_rho = wp.array(np.concatenate([x_np, np.ones((n, 1), np.float32)], axis=1), dtype=wp.vec4, device=device)
    rec.v_p = rec.x_rho
    inputs = kn.ListInputs()
    inputs.radius = float(radius)
    outputs = kn.ListOutputs()
    outputs.count = wp.zeros(n, dtype=int, device=device)
    outputs.index = wp.full((n, width), -1, dtype=int, device=device)
    reach = wp.zeros(1, dtype=float, device=device)
    kn.launch(kn.LIST_NEIGHBOURS, cells, reach, kc.SphConstants(), rec, inputs, outputs, device)
    return outputs.count.numpy(), outputs.index.numpy()
