"""The cut of a scene into slabs along one axis, one slab per rank of a decomposed run (``warp_sph.parallel``).

Cuts are planes ``SUBPLANES`` per cell of the cell grid, placed so each slab carries an equal share of the
weighted particle count (fluid 1, boundary ``BOUNDARY_WEIGHT``: what a wall particle costs in the passes); a
slab is at least one support wide. The halo of a slab is ``depth`` supports plus ``HALO_MARGIN``. Everything
here is host-side NumPy: the geometry of the cut, not the exchange.
"""

import dataclasses
import math

import numpy as np

from warp_sph.errors import SceneError
from warp_sph.schemes.base import reach

BOUNDARY_WEIGHT = 0.15  # a boundary particle's cost over a fluid one's: 0.13 fitted on dam_break_3d, 2 CPU ranks
SUBPLANES = 4  # candidate cut planes per cell: a cell of dam_break_3d holds ~6 % of its fluid, too coarse a step
HALO_MARGIN = 0.125  # supports added to the halo for a step's displacement (at Mach 0.1 a step moves 0.01)


@dataclasses.dataclass
class Slabs:
    """The cut of the domain into one slab per rank along ``axis``.

    Attributes:
        axis: The cut axis (0, 1, 2).
        origin: Coordinate of the first candidate plane [m] (a plane of the cell grid).
        width: Spacing of the candidate planes: a cell of the grid, support / cells per support [m].
        planes: Number of plane intervals the cut may use.
        cuts: (ranks - 1,) float32 interior cut coordinates [m], increasing; slab r is [cuts[r-1], cuts[r]).
        halo: Halo width [m].
        period: Period along the axis (a periodic cut axis) or 0 [m].
        min_planes: Plane intervals a slab holds at least (one support).
    """

    axis: int
    origin: float
    width: float
    planes: int
    cuts: np.ndarray
    halo: float
    period: float = 0.0
    min_planes: int = 1

    @property
    def ranks(self) -> int:
        return len(self.cuts) + 1

    def edges(self) -> np.ndarray:
        """(ranks + 1,) slab ends [m]: +-1e30 at the two open ends, the period's ends along a periodic axis."""
        lo, hi = (self.origin, self.origin + self.period) if self.period > 0 else (-1.0e30, 1.0e30)
        return np.concatenate([[lo], self.cuts.astype(np.float64), [hi]])

    def wrap(self, coord: np.ndarray) -> np.ndarray:
        """Coordinates along the axis moved into one period (unchanged for a non-periodic axis)."""
        if self.period <= 0:
            return coord
        p = np.float32(self.period)
        return (coord - p * np.floor((coord - np.float32(self.origin)) / p)).astype(np.float32)

    def owner(self, coord: np.ndarray) -> np.ndarray:
        """The rank owning each (wrapped, float32) coordinate; compared in float32 exactly as the device's
        ``owns`` compares."""
        return np.searchsorted(self.cuts, np.asarray(coord, dtype=np.float32), side="right")

    def halo_images(self, coord: np.ndarray, rank: int):
        """Yields ``(target, shift, mask)``: the particles at (wrapped) ``coord`` of ``rank``'s slab whose image
        ``coord + shift`` lies within the halo of ``target``'s slab."""
        edges = self.edges()
        shifts = (0.0, -self.period, self.period) if self.period > 0 else (0.0,)
        for target in range(self.ranks):
            lo, hi = edges[target] - self.halo, edges[target + 1] + self.halo
            for shift in shifts:
                if target == rank and shift == 0.0:
                    continue
                c = coord.astype(np.float64) + shift
                mask = (c >= lo) & (c < hi)
                if mask.any():
                    yield target, shift, mask

    def weights_per_plane(self, coord: np.ndarray, fluid: np.ndarray) -> np.ndarray:
        """(planes,) weighted particle count per plane interval (fluid 1, boundary ``BOUNDARY_WEIGHT``)."""
        k = np.clip(np.floor((np.asarray(coord, np.float64) - self.origin) / self.width), 0, self.planes - 1)
        w = np.where(fluid, 1.0, BOUNDARY_WEIGHT)
        return np.bincount(k.astype(np.int64), weights=w, minlength=self.planes)

    def balance(self, weights: np.ndarray) -> np.ndarray:
        """Cuts (float32) that split the plane intervals' ``weights`` into ``ranks`` equal shares, each slab at
        least ``min_planes`` intervals."""
        n, m = self.ranks, self.min_planes
        cum = np.cumsum(weights)
        total = cum[-1]
        cuts = []
        last = 0
        for r in range(1, n):
            k = int(np.searchsorted(cum, total * r / n, side="left")) + 1  # intervals [0, k) left of the cut
            k = min(max(k, last + m), self.planes - (n - r) * m)
            cuts.append(k)
            last = k
        return np.float32(self.origin + self.width * np.array(cuts, dtype=np.float64))

    def loads(self, weights: np.ndarray) -> np.ndarray:
        """(ranks,) weight each slab carries under the current cuts."""
        k = np.round((self.cuts.astype(np.float64) - self.origin) / self.width).astype(np.int64)
        return np.add.reduceat(weights, np.concatenate([[0], k])) if len(weights) else np.zeros(self.ranks)


def decompose(model, scene, ranks: int, depth: int, cells_per_support: int = 1) -> Slabs:
    """Slabs of ``model``'s particles for ``ranks`` ranks, balanced by weighted count: cut along the longest
    non-periodic axis of the domain (a periodic one only when every axis is periodic), on the planes of the
    cell grid (``cells_per_support`` per support), each slab at least one support wide.

    Raises:
        SceneError: more ranks than the axis has cell slabs, or moving walls across a periodic cut axis.
    """
    period = model.period if model.period is not None else np.zeros(3)
    axis = cut_axis(model)
    support = model.support
    k = int(cells_per_support)
    width = support / (k * SUBPLANES)
    if period[axis] > 0:
        if any(b.motion is not None for b in scene.boundaries):
            raise SceneError(
                "mpiexec -n",
                "moving walls in a domain periodic along every axis cannot be cut across ranks; run on one rank",
                scene.source,
            )
        origin, length = float(model.domain_min[axis]), float(period[axis])
        planes = int(math.floor(length / width))
    else:
        lower, upper = (float(c[axis]) for c in reach(model))
        origin = lower - support  # the cell grid's own origin
        planes = int(math.ceil((upper + support - origin) / width))
    per_support = k * SUBPLANES
    if planes // per_support < ranks:
        raise SceneError(
            "mpiexec -n",
            f"{ranks} ranks, but the domain has only {planes // per_support} cell slabs of one support "
            f"({support:g} m) along {'xyz'[axis]}: run at most {planes // per_support} ranks",
            scene.source,
        )
    halo = (depth + HALO_MARGIN) * support
    slabs = Slabs(axis, origin, width, planes, np.zeros(ranks - 1, np.float32), halo, float(period[axis]), per_support)
    coord = slabs.wrap(model.x[:, axis].astype(np.float32))
    fluid = np.arange(model.n) < model.n_fluid
    slabs.cuts = slabs.balance(slabs.weights_per_plane(coord, fluid))
    return slabs


def cut_axis(model) -> int:
    """The longest non-periodic axis of the domain (the longest periodic one when every axis is periodic)."""
    d = model.dimensions
    span = model.domain_max[:d] - model.domain_min[:d]
    period = model.period if model.period is not None else np.zeros(3)
    closed = [a for a in range(d) if period[a] <= 0]
    return max(closed or list(range(d)), key=lambda a: span[a])
