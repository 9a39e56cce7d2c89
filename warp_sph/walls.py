"""Wall geometry for the modified dynamic boundary (mDBC, English et al. 2022): each boundary particle's ghost node.

A boundary particle b at x_b gets the offset g_b = 2 (x_s - x_b) to its ghost node x_b + g_b, x_s the nearest
point of the wall's face that the fluid sees: the ghost is the particle mirrored through the face into the fluid,
and its unit normal is g_b / |g_b|. At a tank's or box's edge or corner the particle is mirrored through the edge
or corner point (both faces count), as DualSPHysics does. Faces:

- ``tank``: the inside box [min, max] (open at the top with ``open_top``); its wall particles lie outside it, so
  x_s is x_b clipped to the box.
- ``box``: a solid whose particles lie inside it; x_s is on the nearest *exposed* face, one whose outside (half a
  spacing beyond the face, at the particle's own place along the face) is inside the domain and holds no other
  boundary particle. A box standing on a tank's floor therefore mirrors its bottom layers through its sides,
  not into the floor.
- ``mesh``: the closest point of the surface (``wp.Mesh`` query), whatever the side.

A particle with no exposed face (the core of a buried solid) gets g_b = 0. Offsets are in the scene's frame at
t = 0; a moving wall's rotate with it (``kernels.corrections.MDBC``).
"""

import numpy as np

from warp_sph import geometry
from warp_sph.geometry import near

# Faces nearer than the nearest by less than this fraction of a spacing count as equally near (edges, corners).
TIE = 1.0e-3


def _tank_offsets(pts: np.ndarray, lo: np.ndarray, hi: np.ndarray, open_axis) -> np.ndarray:
    upper = hi.astype(np.float64).copy()
    if open_axis is not None:
        upper[open_axis] = np.inf
    return 2.0 * (np.clip(pts, lo, upper) - pts)


def _exposed(test: np.ndarray, boundary: np.ndarray, domain, period, dp: float) -> np.ndarray:
    """Mask of face test points (k, d) that lie in the domain and away from every boundary particle."""
    lo, hi = domain
    test = test.copy()
    ok = np.ones(len(test), dtype=bool)
    for a in range(test.shape[1]):
        if period[a] > 0.0:
            test[:, a] = lo[a] + np.mod(test[:, a] - lo[a], period[a])
        else:
            ok &= (test[:, a] >= lo[a]) & (test[:, a] <= hi[a])
    idx = np.flatnonzero(ok)
    ok[idx] = ~near(test[idx], boundary, 0.5 * dp)
    return ok


def _box_offsets(pts, lo, hi, boundary, domain, period, dp) -> np.ndarray:
    """Offsets of a solid box's particles (k, d) through their nearest exposed faces (see the module docstring)."""
    k, d = pts.shape
    dist = np.full((k, 2 * d), np.inf)
    for a in range(d):
        for side, face in enumerate((lo[a], hi[a])):
            outward = -1.0 if side == 0 else 1.0
            test = pts.copy()
            test[:, a] = face + outward * 0.5 * dp
            exposed = _exposed(test, boundary, domain, period, dp)
            dist[:, 2 * a + side] = np.where(exposed, np.abs(pts[:, a] - face), np.inf)
    nearest = dist.min(axis=1)
    offsets = np.zeros((k, d))
    for a in range(d):
        for side, face in enumerate((lo[a], hi[a])):
            use = np.isfinite(nearest) & (dist[:, 2 * a + side] <= nearest + TIE * dp)
            offsets[use, a] = 2.0 * (face - pts[use, a])
    return offsets


def _mesh_offsets(mesh, pts: np.ndarray, reach: float) -> np.ndarray:
    import warp as wp

    from warp_sph.kernels import geometry as kg

    device = wp.get_device("cpu")
    wmesh = wp.Mesh(
        points=wp.array(mesh.points.astype(np.float32), dtype=wp.vec3, device=device),
        indices=wp.array(mesh.triangles.astype(np.int32).ravel(), dtype=int, device=device),
    )
    x = wp.array(pts.astype(np.float32), dtype=wp.vec3, device=device)
    closest = wp.zeros(len(pts), dtype=wp.vec3, device=device)
    wp.launch(kg.closest_point, len(pts), inputs=[wmesh.id, x, float(reach)], outputs=[closest], device=device)
    return 2.0 * (closest.numpy().astype(np.float64) - pts)


def ghost_offsets(scene, boundary: np.ndarray, bodies: list, dp: float, up: int) -> np.ndarray:
    """Each boundary particle's offset to its ghost node, (n_boundary, d) [m] in boundary order.

    Args:
        scene: The validated scene.
        boundary: (n_boundary, d) boundary particles, as the builder made them.
        bodies: ``[name, first, end]`` per boundary (its particles' range in ``boundary``).
        dp: Particle spacing [m].
        up: The axis against gravity (a tank's open top).
    """
    d = scene.dimensions
    out = np.zeros((len(boundary), d))
    domain = (np.array(scene.domain.min, np.float64), np.array(scene.domain.max, np.float64))
    period = np.array([domain[1][a] - domain[0][a] if "xyz"[a] in scene.periodic else 0.0 for a in range(d)])
    for bi, ((_name, first, end), b) in enumerate(zip(bodies, scene.boundaries, strict=True)):
        if end == first:
            continue
        pts = boundary[first:end].astype(np.float64)
        if b.type == "tank":
            out[first:end] = _tank_offsets(pts, np.array(b.min), np.array(b.max), up if b.open_top else None)
        elif b.type == "box":
            out[first:end] = _box_offsets(pts, np.array(b.min), np.array(b.max), boundary, domain, period, dp)
        else:
            mesh = geometry.load(b, f"boundaries[{bi}]", scene.base_dir, scene.source)
            p3 = np.zeros((len(pts), 3))
            p3[:, :d] = pts
            layers = int(np.ceil(np.max(np.abs(pts.max(axis=0) - pts.min(axis=0))) / dp)) + 1
            out[first:end] = _mesh_offsets(mesh, p3, layers * dp)[:, :d]
    return out
