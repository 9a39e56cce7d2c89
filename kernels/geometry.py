"""Point queries against a triangle mesh (``wp.Mesh``), for sampling particles from CAD geometry.

The inside test is the mesh's generalised winding number (Jacobson et al. 2013, Warp's
``mesh_query_point_sign_winding_number``), robust to small gaps and self-intersections; the distance is to the
closest point on the surface.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def inside_distance(
    mesh: wp.uint64,
    x: wp.array[wp.vec3],
    max_distance: float,
    inside_out: wp.array[int],
    distance_out: wp.array[float],
):
    """For each point x [m]: 1 if inside the closed surface, else 0; and the distance to the surface [m]
    (``max_distance`` where none is closer)."""
    i = wp.tid()
    q = wp.mesh_query_point_sign_winding_number(mesh, x[i], max_distance)
    if q.result:
        closest = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
        distance_out[i] = wp.length(closest - x[i])
        if q.sign < 0.0:
            inside_out[i] = 1
        else:
            inside_out[i] = 0
    else:
        distance_out[i] = max_distance
        inside_out[i] = 0


@wp.kernel
def inside_rows(
    mesh: wp.uint64,
    origin: wp.vec3,
    spacing: wp.vec3,
    nx: int,
    ny: int,
    inside_out: wp.array2d[int],
    bad_out: wp.array[int],
):
    """Inside flags of a block of lattice points ``origin + (i, j, k) * spacing``, one thread per row (j, k)
    along x:
    a ray cast along +x from before the row counts the surface's crossings, entering (the ray meets a face from
    its front) and leaving, so each point between two crossings knows its depth. For closed meshes; about
    ``nx`` times fewer mesh queries than a point-by-point test. A second hit at the same place with the same
    sign (the ray through an edge shared by two triangles) is not counted twice; a row whose crossings do not
    balance (the ray grazed a vertex or a fold) is marked in ``bad_out`` for a point-by-point test."""
    row = wp.tid()
    j = row % ny
    k = row // ny
    dp = spacing[0]
    start = origin + wp.vec3(-dp, float(j) * spacing[1], float(k) * spacing[2])
    direction = wp.vec3(1.0, 0.0, 0.0)
    span = float(nx + 1) * dp
    # Restart each cast past the last hit by more than float32 round-off at these coordinates.
    step = 1.0e-3 * dp
    t = float(0.0)
    last_t = float(-1.0)
    last_sign = float(0.0)
    depth = int(0)
    i = int(0)
    done = bool(False)
    while not done:
        q = wp.mesh_query_ray(mesh, start + t * direction, direction, span - t)
        t_hit = span
        if q.result:
            t_hit = t + q.t
        # Points before the crossing take the current depth (x_i = start + (i + 1) dp along the ray).
        while i < nx and float(i + 1) * dp < t_hit:
            if depth > 0:
                inside_out[row, i] = 1
            else:
                inside_out[row, i] = 0
            i += 1
        if not q.result:
            done = True
        else:
            sign = float(1.0)
            if q.sign < 0.0:
                sign = -1.0
            if not (t_hit - last_t < 2.0 * step and sign == last_sign):
                if sign > 0.0:
                    depth += 1
                else:
                    depth -= 1
            last_t = t_hit
            last_sign = sign
            t = t_hit + step
    if depth != 0:
        bad_out[row] = 1


@wp.kernel
def surface_distance(mesh: wp.uint64, x: wp.array[wp.vec3], max_distance: float, distance_out: wp.array[float]):
    """Distance [m] from each point to the surface, ``max_distance`` where none is closer (a cheap bounded
    search: no inside test)."""
    i = wp.tid()
    q = wp.mesh_query_point_no_sign(mesh, x[i], max_distance)
    if q.result:
        distance_out[i] = wp.length(wp.mesh_eval_position(mesh, q.face, q.u, q.v) - x[i])
    else:
        distance_out[i] = max_distance


@wp.kernel
def closest_point(mesh: wp.uint64, x: wp.array[wp.vec3], max_distance: float, closest_out: wp.array[wp.vec3]):
    """The surface point nearest each point [m] (the point itself where none lies within ``max_distance``):
    the face an mDBC wall particle is mirrored through (``warp_sph.walls``)."""
    i = wp.tid()
    q = wp.mesh_query_point_no_sign(mesh, x[i], max_distance)
    if q.result:
        closest_out[i] = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
    else:
        closest_out[i] = x[i]
