"""Host-side builder: turns a validated scene into particles and solver constants, once, before upload.

Particle layout: fluid first, then boundary particles. Every block (fluid block, tank inside, solid box)
is filled with n = round(L / dp) particles per axis at spacing s = L / n, centred in their cells
(``min + (i + 1/2) s``), so a block is filled from face to face whatever its size; s differs from dp by at
most dp / (2n). A tank's wall layers continue its inside lattice outward, the first one half a spacing
outside each inside face, so fluid that fills a tank meets its walls at the spacing it has inside. Every
particle's mass is rho0 times the fluid's lattice cell (prod s, not dp^d), so a block starts at rest density
on the spacing it is filled at (:func:`_fluid_cell`).
"""

import math

import numpy as np

from warp_sph import geometry, walls
from warp_sph.geometry import near
from warp_sph.model import GAMMA, Model
from warp_sph.scene import Scene, SceneError, body_names
from warp_sph.smoothing import KERNELS


def _fit(lo, hi, dp):
    """Particles per axis and the spacing that fills [lo, hi] exactly."""
    length = np.asarray(hi, dtype=np.float64) - np.asarray(lo, dtype=np.float64)
    counts = np.maximum(1, np.round(length / dp)).astype(np.int64)
    return counts, length / counts


def _lattice(lo, hi, dp, dims):
    counts, spacing = _fit(lo, hi, dp)
    axes = [lo[a] + (np.arange(counts[a]) + 0.5) * spacing[a] for a in range(dims)]
    grid = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grid], axis=1)


def _fluid_cell(cells: np.ndarray, block_id: np.ndarray, d: int, log: list) -> float:
    """The volume [m^d] every fluid particle stands for: the mean of the lattice cells the particles start in
    (``cells``: each fluid block's cell; ``block_id``: (n_fluid,) each particle's block), so that m = rho0 V
    makes a block's summation density rho0 on the spacing it is filled at (within dp / (2 n) of dp per axis),
    not on dp. With m = rho0 dp^d a block of 20 layers at H / 20 for dp = H / 20.5 holds 5 % more water than
    its mass, and its still pressure reads up to 5 % of rho0 g H off. Blocks on different cells share one
    mass: the run's log says by how much each one's density is then off."""
    if len(block_id) == 0:
        return float(np.mean(cells))
    mean = float(np.mean(cells[block_id]))
    for b in np.unique(block_id):
        own = float(cells[b])
        if abs(own / mean - 1.0) > 1e-3:
            log.append(
                f"fluid_blocks[{b}] starts at {100.0 * (mean / own - 1.0):+.2f} % of rest density: its lattice cell "
                f"({own:.4g} m^{d}) differs from the fluid's mean ({mean:.4g}); a particle_spacing dividing every "
                "block's size gives them one cell"
            )
    return mean


def _index_lattice(lo_index, hi_index, dims):
    axes = [np.arange(lo_index[a], hi_index[a]) for a in range(dims)]
    grid = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grid], axis=1)


def _mesh_particles(scene: Scene, sec, path: str, dp: float, shell=None, log=None) -> np.ndarray:
    """Lattice particles (n, 3) inside a mesh section (all of them for fluid, ``shell`` [m] deep for a wall)."""
    mesh = geometry.load(sec, path, scene.base_dir, scene.source)
    clip = (np.array(scene.domain.min, np.float64), np.array(scene.domain.max, np.float64)) if shell is None else None
    pts, seconds = geometry.sample(mesh, dp, shell=shell, clip=clip)
    what = "fluid particles" if shell is None else "boundary particles"
    if len(pts) == 0:
        raise SceneError(
            path,
            f"{mesh.label} yields no {what} at particle_spacing {dp:g} m (bounds "
            f"{np.round(mesh.bounds[0], 6).tolist()}..{np.round(mesh.bounds[1], 6).tolist()}): refine the spacing "
            "or check the mesh's scale",
            scene.source,
        )
    if log is not None:
        log.append(f"{mesh.label}: {len(mesh.triangles)} triangles, {len(pts)} {what}, sampled in {seconds:.2f} s")
    return pts


def _boundary_particles(scene: Scene, dp: float, layers_auto: int, log=None, bodies=None):
    """Particles (n, d) of every tank, box and mesh, later boundaries skipping places an earlier one holds.
    ``bodies`` (a list) receives [name, first, end] per boundary: its particles' range among the boundary
    particles."""
    d = scene.dimensions
    up = _up_axis(scene)
    chunks = []
    for bi, b in enumerate(scene.boundaries):
        layers = layers_auto if b.layers == "auto" else b.layers
        if b.type == "mesh":
            pts = _mesh_particles(scene, b, f"boundaries[{bi}]", dp, shell=layers * dp, log=log)
            if chunks:
                pts = pts[~near(pts, np.concatenate(chunks), 0.5 * dp)]
            chunks.append(pts)
            continue
        lo, hi = np.array(b.min), np.array(b.max)
        n_in, spacing = _fit(lo, hi, dp)
        if b.type == "tank":
            idx = _index_lattice(-layers * np.ones(d, np.int64), n_in + layers, d)
            outside = np.any((idx < 0) | (idx >= n_in), axis=1)
            if b.open_top:
                outside &= idx[:, up] < n_in[up]
            idx = idx[outside]
            # The inside's lattice continued outward, so fluid filling the tank sees one uniform lattice.
            pts = lo + (idx + 0.5) * spacing
        else:
            if np.any(hi - lo < dp * (1 - 1e-6)):
                raise SceneError(
                    f"boundaries[{bi}]",
                    f"box is thinner than one particle spacing ({dp:g} m): min {b.min} max {b.max}",
                    scene.source,
                )
            idx = _index_lattice(np.zeros(d, np.int64), n_in, d)
            # A solid only needs `layers` particles inward from each face; its core never meets fluid.
            shell = np.any((idx < layers) | (idx >= n_in - layers), axis=1)
            pts = lo + (idx[shell] + 0.5) * spacing
        if chunks:
            pts = pts[~near(pts, np.concatenate(chunks), 0.5 * dp)]
        chunks.append(pts)
    if bodies is not None:  # one chunk per boundary, in order
        ends = np.cumsum([len(c) for c in chunks]).tolist()
        bodies.extend([name, end - len(c), end] for name, c, end in zip(body_names(scene), chunks, ends, strict=True))
    if not chunks:
        return np.zeros((0, d))
    return np.concatenate(chunks)


def velocity_field(field, pts: np.ndarray, rho0: float):
    """Initial velocity (n, d) [m/s] and pressure (n,) [Pa] of a named field at lattice points (n, d).

    taylor_green (2D; in 3D the same field in every x-y plane): u = -U cos(k x) sin(k y),
    v = U sin(k x) cos(k y), p = -rho0 U^2 / 4 (cos(2 k x) + cos(2 k y)), k = 2 pi / L.
    """
    n, d = pts.shape
    if field is None:
        return np.zeros((n, d)), np.zeros(n)
    u0, k = field.amplitude, 2.0 * math.pi / field.wavelength
    x, y = pts[:, 0], pts[:, 1]
    v = np.zeros((n, d))
    v[:, 0] = -u0 * np.cos(k * x) * np.sin(k * y)
    v[:, 1] = u0 * np.sin(k * x) * np.cos(k * y)
    p = -rho0 * u0 * u0 / 4.0 * (np.cos(2 * k * x) + np.cos(2 * k * y))
    return v, p


def _up_axis(scene: Scene) -> int:
    g = np.array(scene.gravity)
    if not np.any(g):
        return scene.dimensions - 1
    return int(np.argmax(np.abs(g)))


# Memory per particle, with margin: the peak resident memory of building and running on the CPU grows by
# 176 B per particle (case_dambreak_3d against dam_break_3d, --check, float64 lattices and the wall-clash
# search included), and the device arrays take 142-146 B per particle on a GPU (benchmarks/README.md).
HOST_BYTES_PER_PARTICLE = 250
DEVICE_BYTES_PER_PARTICLE = 160


def _layers(scene: Scene) -> int:
    info = KERNELS[scene.solver.kernel]
    ratio = info.default_ratio if scene.solver.smoothing_ratio == "auto" else scene.solver.smoothing_ratio
    return max(1, math.ceil(info.support * ratio - 1e-6))


def _extent(scene: Scene, sec, path: str):
    """(lower, upper) of a box section, or of a mesh section's bounding box [m] (Python floats)."""
    if sec.type != "mesh":
        return list(sec.min), list(sec.max)
    lo, hi = geometry.load(sec, path, scene.base_dir, scene.source).bounds
    if path.startswith("fluid_blocks"):  # a fluid mesh is filled within the domain only (_mesh_particles)
        lo = np.maximum(lo, scene.domain.min)
        hi = np.maximum(np.minimum(hi, scene.domain.max), lo)
    return lo.tolist(), hi.tolist()


def estimate_particles(scene: Scene) -> int:
    """An upper bound on the particle count of a scene, from its blocks' sizes alone (nothing allocated)."""
    dp = scene.particle_spacing
    layers_auto = _layers(scene)
    # Python integers: the counts of a mistaken spacing overflow NumPy's int64 in 3D.
    total = 0
    for i, blk in enumerate(scene.fluid_blocks):
        lo, hi = _extent(scene, blk, f"fluid_blocks[{i}]")
        total += math.prod(max(1, round((b - a) / dp)) for a, b in zip(lo, hi, strict=True))
    for i, b in enumerate(scene.boundaries):
        layers = layers_auto if b.layers == "auto" else b.layers
        if b.type == "mesh":  # at most the lattice of its bounding box
            lo, hi = _extent(scene, b, f"boundaries[{i}]")
            total += math.prod(max(1, round((c - a) / dp) + 1) for a, c in zip(lo, hi, strict=True))
            continue
        n_in = [max(1, round((hi - lo) / dp)) for lo, hi in zip(b.min, b.max, strict=True)]
        if b.type == "tank":
            total += math.prod(n + 2 * layers for n in n_in) - math.prod(n_in)
        else:
            total += math.prod(n_in) - math.prod(max(0, n - 2 * layers) for n in n_in)
    return total


def available_memory(device) -> tuple:
    """(host bytes available, device bytes available or None for the CPU)."""
    import os

    host = None
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    host = int(line.split()[1]) * 1024
    except OSError:
        pass
    if host is None:
        host = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    dev = getattr(device, "free_memory", None) if getattr(device, "is_cuda", False) else None
    return host, dev


def check_size(scene: Scene, device) -> int:
    """Refuses a scene whose particles cannot fit in memory, before anything is allocated.

    Returns:
        The estimated particle count.

    Raises:
        SceneError: naming ``particle_spacing``, the estimate and the memory available.
    """
    n = estimate_particles(scene)
    host, dev = available_memory(device)
    need_host = n * HOST_BYTES_PER_PARTICLE  # on the CPU device the run's arrays are in that peak
    gib = 2.0**30
    where, need, have = "this machine", need_host, host
    if dev is not None and n * DEVICE_BYTES_PER_PARTICLE > dev:
        where, need, have = f"device {device}", n * DEVICE_BYTES_PER_PARTICLE, dev
    if need > have:
        raise SceneError(
            "particle_spacing",
            f"{scene.particle_spacing!r} m gives about {n:.3g} particles, which need about {need / gib:.3g} GiB; "
            f"{where} has {have / gib:.3g} GiB available: use a larger spacing",
            scene.source,
        )
    return n


# c0 = MACH_FACTOR x the fastest expected speed keeps the Mach number at 0.1, so density varies by about 1 %.
MACH_FACTOR = 10.0


def sound_speed(scene: Scene, fluid_height: float, fluid_top: float, vel: np.ndarray, up: int) -> tuple:
    """The reference speed of sound c0 [m/s] and why it was chosen.

    ``solver.sound_speed`` if given, else 10 x ``solver.expected_max_speed``, whose auto value is the fastest
    speed a gravity-driven flow of this scene can reach: the larger of the dam-break surge front 2 sqrt(g H)
    (Ritter's solution, H the highest fluid column), free fall sqrt(2 g dz) from the highest fluid to the
    domain's floor, and the largest initial speed.
    """
    s = scene.solver
    if s.sound_speed != "auto":
        return float(s.sound_speed), "solver.sound_speed"
    if s.expected_max_speed != "auto":
        vmax = float(s.expected_max_speed)
        return MACH_FACTOR * vmax, f"auto: {MACH_FACTOR:g} x solver.expected_max_speed = {vmax:.4g} m/s (Mach 0.1)"
    g = float(np.linalg.norm(scene.gravity))
    surge = 2.0 * math.sqrt(g * fluid_height)
    drop = fluid_top - scene.domain.min[up]
    fall = math.sqrt(2.0 * g * max(drop, 0.0))
    v0 = float(np.max(np.linalg.norm(vel, axis=1))) if len(vel) else 0.0
    vmax = max(surge, fall, v0)
    reason = (
        f"auto: {MACH_FACTOR:g} x the fastest expected speed {vmax:.3g} m/s for Mach 0.1 (largest of the surge "
        f"2 sqrt(g H) = {surge:.3g}, free fall sqrt(2 g dz) = {fall:.3g}, initial |v0| = {v0:.3g} m/s); set "
        "solver.expected_max_speed or solver.sound_speed to change it"
    )
    return MACH_FACTOR * vmax, reason


def build(scene: Scene) -> Model:
    """Generates the particles of a validated scene and derives the solver constants.

    Raises:
        SceneError: If the geometry is inconsistent in a way only the particles show (fluid inside a wall).
    """
    d = scene.dimensions
    dp = scene.particle_spacing
    info = KERNELS[scene.solver.kernel]
    ratio = info.default_ratio if scene.solver.smoothing_ratio == "auto" else scene.solver.smoothing_ratio
    h = ratio * dp
    support = info.support * h
    layers_auto = _layers(scene)
    up = _up_axis(scene)
    g = np.array(scene.gravity, dtype=np.float64)
    rho0 = scene.material.density

    fluid, vel, top, blocks, block_id, p_field, cells = [], [], [], [], [], [], []
    log = []
    for bi, blk in enumerate(scene.fluid_blocks):
        if blk.type == "mesh":
            pts = _mesh_particles(scene, blk, f"fluid_blocks[{bi}]", dp, log=log)
            lo, hi = pts.min(axis=0) - 0.5 * dp, pts.max(axis=0) + 0.5 * dp  # the lattice cells it fills
            v_field, p_blk = np.zeros_like(pts), np.zeros(len(pts))
            cells.append(dp**d)
        else:
            lo, hi = np.array(blk.min), np.array(blk.max)
            pts = _lattice(lo, hi, dp, d)
            v_field, p_blk = velocity_field(blk.velocity_field, pts, rho0)
            cells.append(float(np.prod(_fit(lo, hi, dp)[1])))
        fluid.append(pts)
        vel.append(np.tile(np.array(blk.velocity), (len(pts), 1)) + v_field)
        p_field.append(p_blk)
        top.append(np.full(len(pts), hi[up]))
        blocks.append((lo, hi))
        block_id.append(np.full(len(pts), bi))
    fluid = np.concatenate(fluid)
    block_id = np.concatenate(block_id)
    p_field = np.concatenate(p_field)
    vel = np.concatenate(vel)
    top = np.concatenate(top)

    bodies = []
    bnd = _boundary_particles(scene, dp, layers_auto, log, bodies)
    # A mesh solid displaces the fluid it overlaps (a paddle in a tank, a hull in a flume): fluid inside it,
    # or nearer than one spacing to its wall particles, is left out. Boxes and tanks do not: fluid in them
    # is a mistake in the scene, refused below.
    keep = np.ones(len(fluid), dtype=bool)
    for bi, ((_name, first, end), b) in enumerate(zip(bodies, scene.boundaries, strict=True)):
        if b.type != "mesh" or end == first:
            continue
        mesh = geometry.load(b, f"boundaries[{bi}]", scene.base_dir, scene.source)
        out = geometry.inside(mesh, fluid) | near(fluid, bnd[first:end], dp * (1.0 - 1e-6))
        if np.any(out & keep):
            log.append(f"{mesh.label} displaces {int(np.count_nonzero(out & keep))} fluid particles")
        keep &= ~out
    fluid, vel, top, block_id, p_field = fluid[keep], vel[keep], top[keep], block_id[keep], p_field[keep]
    mass = rho0 * _fluid_cell(np.array(cells), block_id, d, log)
    clash = near(fluid, bnd, 0.5 * dp)
    if np.any(clash):
        k = int(np.argmax(clash))
        raise SceneError(
            f"fluid_blocks[{block_id[k]}]",
            f"{int(clash.sum())} fluid particle(s) lie inside a wall (first at {fluid[k].round(6).tolist()}); "
            "move the fluid inside the tank or away from the walls",
            scene.source,
        )

    heights = [b[1][up] - b[0][up] for b in blocks]
    fluid_height = max(max(b[1][up] for b in blocks) - min(b[0][up] for b in blocks), max(heights))
    c0, c0_reason = sound_speed(scene, fluid_height, max(b[1][up] for b in blocks), vel, up)
    b_tait = rho0 * c0 * c0 / GAMMA

    def pad(a, fill=0.0):
        out = np.full((len(a), 3), fill, dtype=np.float64)
        out[:, :d] = a
        return out

    g3 = np.zeros(3)
    g3[:d] = g
    f3 = np.zeros(3)
    f3[:d] = scene.body_force
    dmin = np.full(3, -1e30)
    dmax = np.full(3, 1e30)
    dmin[:d] = scene.domain.min
    dmax[:d] = scene.domain.max
    model = Model(
        x=np.concatenate([pad(fluid), pad(bnd)]).astype(np.float32),
        v=np.concatenate([pad(vel), np.zeros((len(bnd), 3))]).astype(np.float32),
        rho=np.zeros(len(fluid) + len(bnd), dtype=np.float32),
        n_fluid=len(fluid),
        dimensions=d,
        dp=dp,
        h=h,
        support=support,
        mass=mass,
        rho0=rho0,
        c0=c0,
        b_tait=b_tait,
        gravity=g3,
        up_axis=up,
        domain_min=dmin,
        domain_max=dmax,
        fluid_height=fluid_height,
        body_force=f3,
        period=np.array([dmax[a] - dmin[a] if "xyz"[a] in scene.periodic else 0.0 for a in range(3)]),
        c0_reason=c0_reason,
    )
    # Hydrostatic start: a fluid particle's depth below its block's top; a wall particle's depth below the
    # top of the fluid above it (blocks whose horizontal extent, widened by the support, covers it).
    rho_f = model.hydrostatic_density(top - fluid[:, up])
    if np.any(p_field):
        # Add the velocity field's own pressure: rho = rho0 (1 + p / B)^(1/7) of the summed pressure.
        p_total = b_tait * ((rho_f / rho0) ** GAMMA - 1.0) + p_field
        rho_f = rho0 * np.maximum(1.0 + p_total / b_tait, 1e-6) ** (1.0 / GAMMA)
    depth_b = np.full(len(bnd), -1.0)
    horizontal = [a for a in range(d) if a != up]
    for lo, hi in blocks:
        cover = (
            np.all([(bnd[:, a] >= lo[a] - support) & (bnd[:, a] <= hi[a] + support) for a in horizontal], axis=0)
            if horizontal
            else np.ones(len(bnd), bool)
        )
        depth_b = np.where(cover, np.maximum(depth_b, hi[up] - bnd[:, up]), depth_b)
    rho_b = np.where(depth_b > 0.0, model.hydrostatic_density(depth_b), rho0)
    model.rho = np.concatenate([rho_f, rho_b]).astype(np.float32)
    depth = np.maximum(np.concatenate([top - fluid[:, up], depth_b]), 0.0)
    model.p_hydrostatic = (rho0 * float(np.linalg.norm(g3)) * depth).astype(np.float32)
    model.geometry_log = log
    # Each boundary's particle ids [first, end): boundary particles follow the fluid.
    model.bodies = {name: (len(fluid) + first, len(fluid) + end) for name, first, end in bodies}
    if getattr(scene.solver, "boundary_model", None) == "mdbc":
        model.ghost = pad(walls.ghost_offsets(scene, bnd, bodies, dp, up)).astype(np.float32)
    if any(b.motion is not None for b in scene.boundaries):
        from warp_sph.motion import swept_bounds

        x_body = {i: model.x[first:end].astype(np.float64) for i, (first, end) in enumerate(model.bodies.values())}
        model.swept = swept_bounds(scene, x_body, scene.time.end)
    return model
