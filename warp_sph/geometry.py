"""Geometry from files: triangle meshes (STL, OBJ, PLY through pyvista; ``UsdGeom.Mesh`` prims through usd-core),
placed by a scene's ``scale``, ``rotate`` and ``translate``, and sampled on the scene's lattice with Warp's mesh
queries (:mod:`warp_sph.kernels.geometry`).

A mesh is sampled on the lattice of its bounding box, as the box primitives are: round(L / dp) points per axis
at spacing s = L / round(L / dp), centred in their cells (``min + (i + 1/2) s``), so a box mesh gives exactly
the particles of the ``box`` primitive of the same bounds, and a fill meets a box wall at the spacing it has.
"""

import math
import pathlib
import time

import numpy as np

from warp_sph.errors import SceneError

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".vtk", ".vtp")
USD_SUFFIXES = (".usd", ".usda", ".usdc")


class Mesh:
    """A triangle mesh placed in the scene.

    Attributes:
        points: (n, 3) float64 vertices [m], transformed.
        triangles: (m, 3) int32 vertex indices.
        label: What the scene calls it (its key path and file name), for messages.
    """

    def __init__(self, points, triangles, label):
        self.points = np.asarray(points, dtype=np.float64)
        self.triangles = np.asarray(triangles, dtype=np.int32)
        self.label = label

    @property
    def bounds(self):
        """(lower, upper) corners of the bounding box [m]."""
        return self.points.min(axis=0), self.points.max(axis=0)

    def open_edges(self) -> int:
        """Edges used by one triangle only (0 for a closed, watertight surface)."""
        t = self.triangles
        edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        return int(np.count_nonzero(counts == 1))


def rotation_matrix(degrees) -> np.ndarray:
    """R = Rz Ry Rx for angles [deg] about x, then y, then z (fixed axes)."""
    ax, ay, az = (math.radians(a) for a in degrees)
    rx = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
    ry = np.array([[math.cos(ay), 0, math.sin(ay)], [0, 1, 0], [-math.sin(ay), 0, math.cos(ay)]])
    rz = np.array([[math.cos(az), -math.sin(az), 0], [math.sin(az), math.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _read_triangles(path: pathlib.Path, prim: str, key: str, source: str):
    suffix = path.suffix.lower()
    if suffix in USD_SUFFIXES:
        return _read_usd(path, prim, key, source)
    if suffix not in MESH_SUFFIXES:
        raise SceneError(
            f"{key}.file",
            f"{path.name}: unknown mesh format {suffix!r} (valid: {', '.join(MESH_SUFFIXES + USD_SUFFIXES)})",
            source,
        )
    import pyvista as pv

    from warp_sph.io.quiet import quiet_vtk

    try:
        with quiet_vtk():  # VTK's own error printout: the scene error below says it in one line
            mesh = pv.read(str(path))
        surface = mesh.extract_surface() if not isinstance(mesh, pv.PolyData) else mesh
        surface = surface.triangulate()
    except Exception as err:  # pyvista and VTK raise many kinds for a bad file
        raise SceneError(f"{key}.file", f"{path}: cannot be read as a mesh ({err})", source) from None
    faces = np.asarray(surface.faces)
    if surface.n_cells == 0 or len(faces) == 0:
        raise SceneError(f"{key}.file", f"{path}: cannot be read as a mesh (no triangles in it)", source)
    return np.asarray(surface.points, dtype=np.float64), faces.reshape(-1, 4)[:, 1:]


def _read_usd(path, prim, key, source):
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise SceneError(f"{key}.file", f"{path}: cannot be opened as a USD stage", source)
    if prim:
        target = stage.GetPrimAtPath(prim)
        if not target or not target.IsA(UsdGeom.Mesh):
            raise SceneError(f"{key}.prim", f"{prim!r} is not a UsdGeom.Mesh in {path.name}", source)
    else:
        meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
        if len(meshes) != 1:
            names = ", ".join(str(p.GetPath()) for p in meshes[:5]) or "none"
            raise SceneError(
                f"{key}.prim", f"{path.name} holds {len(meshes)} UsdGeom.Mesh prims ({names}): name one", source
            )
        target = meshes[0]
    mesh = UsdGeom.Mesh(target)
    # The prim's own transform to the stage's world frame, then the scene's placement.
    world = np.array(UsdGeom.Xformable(target).ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
    pts = np.array(mesh.GetPointsAttr().Get(), dtype=np.float64)
    pts = pts @ world[:3, :3] + world[3, :3]
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get(), dtype=np.int64)
    index = np.array(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64)
    tris = []
    start = 0
    for c in counts:  # fan-triangulate each polygon
        for k in range(1, c - 1):
            tris.append((index[start], index[start + k], index[start + k + 1]))
        start += c
    if not tris:
        raise SceneError(f"{key}.file", f"{path}: the mesh holds no triangles", source)
    return pts, np.array(tris, dtype=np.int64)


_CACHE = {}


def load(section, key: str, base_dir, source: str) -> Mesh:
    """The mesh of a scene section with ``file``, ``prim``, ``scale``, ``rotate``, ``translate`` (cached).

    Raises:
        SceneError: naming ``KEY.file`` (missing, unreadable, no triangles) or ``KEY.prim``.
    """
    path = pathlib.Path(section.file)
    if not path.is_absolute():
        path = pathlib.Path(base_dir) / path
    if not path.is_file():
        raise SceneError(f"{key}.file", f"{path}: no such file", source)
    cache_key = (str(path.resolve()), path.stat().st_mtime_ns, section.prim, section.scale, tuple(section.rotate))
    cache_key += (tuple(section.translate),)
    if cache_key not in _CACHE:
        pts, tris = _read_triangles(path, section.prim, key, source)
        pts = (pts * section.scale) @ rotation_matrix(section.rotate).T + np.asarray(section.translate)
        _CACHE[cache_key] = (pts, tris)
    pts, tris = _CACHE[cache_key]
    return Mesh(pts, tris, f"{key} ({path.name})")


def near(points: np.ndarray, others: np.ndarray, radius: float) -> np.ndarray:
    """Mask of ``points`` that lie closer than ``radius`` to any of ``others`` (cell hashing, no SciPy)."""
    if len(points) == 0 or len(others) == 0:
        return np.zeros(len(points), dtype=bool)
    dims = points.shape[1]
    cell_o = np.floor(others / radius).astype(np.int64)
    lo = np.minimum(cell_o.min(axis=0), np.floor(points / radius).astype(np.int64).min(axis=0)) - 2
    span = np.maximum(cell_o.max(axis=0), np.floor(points / radius).astype(np.int64).max(axis=0)) - lo + 3

    def key(c):
        k = np.zeros(len(c), dtype=np.int64)
        for a in range(dims):
            k = k * span[a] + (c[:, a] - lo[a])
        return k

    ko = key(cell_o)
    order = np.argsort(ko, kind="stable")
    ko_sorted = ko[order]
    cell_p = np.floor(points / radius).astype(np.int64)
    hit = np.zeros(len(points), dtype=bool)
    for shift in np.ndindex(*([3] * dims)):
        kp = key(cell_p + (np.array(shift) - 1))
        start = np.searchsorted(ko_sorted, kp, side="left")
        stop = np.searchsorted(ko_sorted, kp, side="right")
        # Cells hold few points; loop over the k-th candidate of each cell.
        depth = int((stop - start).max(initial=0))
        for k in range(depth):
            has = start + k < stop
            idx = np.where(has)[0]
            cand = order[start[idx] + k]
            d2 = np.sum((points[idx] - others[cand]) ** 2, axis=1)
            hit[idx[d2 < radius * radius]] = True
    return hit


def _lattice_block(lower, upper, dp):
    """First point ``lower + s / 2`` (3,), spacing s (3,) and counts n (3,) of the lattice that fills the box
    [lower, upper] face to face: n = round(L / dp), s = L / n per axis (n = 0 below half a spacing)."""
    length = np.asarray(upper, np.float64) - np.asarray(lower, np.float64)
    counts = np.round(length / dp).astype(np.int64)
    spacing = np.where(counts > 0, length / np.maximum(counts, 1), dp)
    return np.asarray(lower, np.float64) + 0.5 * spacing, spacing, counts


def sample(mesh: Mesh, dp: float, shell: float = None, clip=None, device=None):
    """Lattice points (see the module docstring) inside ``mesh``: all of them (``shell`` None: a fluid fill,
    the mesh must be closed) or those within ``shell`` [m] of the surface (a wall's layers). ``clip`` =
    (lower, upper) limits the search box.

    A fill casts one ray per lattice row and counts surface crossings (:func:`kernels.geometry.inside_rows`);
    a shell first keeps the points within ``shell`` of the surface (a bounded distance query), then tests only
    those for inside-ness by the mesh's winding number (robust where a wall's mesh has small gaps).

    Returns:
        ``(points (k, 3), seconds)``.
    """
    import warp as wp

    from warp_sph.kernels import geometry as kg

    start = time.perf_counter()
    lower, upper = mesh.bounds
    if clip is not None:
        lower, upper = np.maximum(lower, clip[0]), np.minimum(upper, clip[1])
    if np.any(upper < lower):
        return np.zeros((0, 3)), time.perf_counter() - start
    first, spacing, counts = _lattice_block(lower, upper, dp)
    if np.any(counts == 0):
        return np.zeros((0, 3)), time.perf_counter() - start
    device = wp.get_device(device)
    wmesh = wp.Mesh(
        points=wp.array(mesh.points.astype(np.float32), dtype=wp.vec3, device=device),
        indices=wp.array(mesh.triangles.astype(np.int32).ravel(), dtype=int, device=device),
        support_winding_number=shell is not None,
    )
    nx, ny, nz = (int(c) for c in counts)
    if shell is None:
        flags = wp.zeros((ny * nz, nx), dtype=int, device=device)
        bad = wp.zeros(ny * nz, dtype=int, device=device)
        wp.launch(
            kg.inside_rows,
            ny * nz,
            inputs=[wmesh.id, wp.vec3(*first.tolist()), wp.vec3(*spacing.tolist()), nx, ny],
            outputs=[flags, bad],
            device=device,
        )
        flags = flags.numpy()
        bad_rows = np.flatnonzero(bad.numpy())
        if len(bad_rows):  # rays that grazed the surface: test their points one by one (winding number)
            wmesh = wp.Mesh(points=wmesh.points, indices=wmesh.indices, support_winding_number=True)
            i = np.tile(np.arange(nx), len(bad_rows))
            r = np.repeat(bad_rows, nx)
            pts = first + np.stack([i, r % ny, r // ny], axis=1) * spacing
            inside = _winding_inside(wmesh, pts, float(np.linalg.norm(upper - lower) + dp), device)
            flags[r, i] = inside
        row, i = np.nonzero(flags)
        idx = np.stack([i, row % ny, row // ny], axis=1)
        idx = idx[np.lexsort((idx[:, 2], idx[:, 1], idx[:, 0]))]  # x slowest, z fastest: the primitives' order
        return first + idx * spacing, time.perf_counter() - start
    axes = [first[a] + np.arange(counts[a]) * spacing[a] for a in range(3)]
    candidates = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    x = wp.array(candidates.astype(np.float32), dtype=wp.vec3, device=device)
    dist = wp.zeros(len(candidates), dtype=float, device=device)
    wp.launch(kg.surface_distance, len(candidates), inputs=[wmesh.id, x, float(shell)], outputs=[dist], device=device)
    near = np.flatnonzero(dist.numpy() < shell)
    if len(near) == 0:
        return np.zeros((0, 3)), time.perf_counter() - start
    inside = _winding_inside(wmesh, candidates[near], float(np.linalg.norm(upper - lower) + dp), device)
    return candidates[near[inside == 1]], time.perf_counter() - start


def inside(mesh: Mesh, points: np.ndarray, device=None) -> np.ndarray:
    """Mask of ``points`` (n, 3) inside ``mesh`` by its winding number (points outside its bounds: False)."""
    import warp as wp

    lower, upper = mesh.bounds
    mask = np.zeros(len(points), dtype=bool)
    cand = np.flatnonzero(np.all((points >= lower) & (points <= upper), axis=1))
    if len(cand) == 0:
        return mask
    device = wp.get_device(device)
    wmesh = wp.Mesh(
        points=wp.array(mesh.points.astype(np.float32), dtype=wp.vec3, device=device),
        indices=wp.array(mesh.triangles.astype(np.int32).ravel(), dtype=int, device=device),
        support_winding_number=True,
    )
    mask[cand] = _winding_inside(wmesh, points[cand], float(np.linalg.norm(upper - lower)), device) == 1
    return mask


def _winding_inside(wmesh, points, reach, device):
    """1 where a point (n, 3) is inside ``wmesh`` (built with winding-number support) by its winding number."""
    import warp as wp

    from warp_sph.kernels import geometry as kg

    x = wp.array(points.astype(np.float32), dtype=wp.vec3, device=device)
    inside = wp.zeros(len(points), dtype=int, device=device)
    dist = wp.zeros(len(points), dtype=float, device=device)
    wp.launch(kg.inside_distance, len(points), inputs=[wmesh.id, x, reach], outputs=[inside, dist], device=device)
    return inside.numpy()
