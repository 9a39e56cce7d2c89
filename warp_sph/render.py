"""Offline rendering of a run's output directory with pyvista, off screen (no display or GPU needed).

``python -m warp_sph render OUTPUT_DIR [--to DIR] [--movie out.mp4|out.gif] [--color-by speed|pressure|density]
[--camera iso|side|top|x,y,z] [--size 1280x720] [--points|--surface] [--frames a:b:step]``

Reads the ``.pvd`` series and the boundary ``.vtp`` the run wrote (or, without them, the USD stage);
writes one PNG per frame with a colour bar (with units) and the simulated time, and optionally a GIF
(Pillow) or MP4 (imageio-ffmpeg, the ``movie`` extra). ``--surface`` renders the free surface: the SPH
volume fraction splatted on a grid of spacing dp/2, its 0.5 isosurface in 3D or the region above 0.5 in 2D,
coloured by the chosen field.
"""

import argparse
import json
import os
import pathlib
import sys
import xml.etree.ElementTree as ET

import numpy as np

from warp_sph.io.quiet import quiet_vtk

UNITS = {"speed": "speed [m/s]", "pressure": "pressure [Pa]", "density": "density [kg/m^3]"}
BACKGROUND = "white"
# The tank (the first boundary) and then each further boundary, in turn.
WALL_COLOURS = ("#b0b0b0", "#8c564b", "#d62728", "#9467bd", "#e377c2", "#17becf")
# A 2D image's colour bar: vertical, in the strip at the right that the 2D camera leaves free.
BAR_2D = {"vertical": True, "position_x": 0.87, "position_y": 0.15, "width": 0.06, "height": 0.7}
# The fraction of a 2D image's width the scene may fill (the rest holds the colour bar).
SCENE_WIDTH_2D = 0.82


class RenderError(ValueError):
    """Bad render arguments or an output directory without a readable series."""


def read_series(directory):
    """``(name, [(time, source), ...], boundary_source, run_info)`` of an output directory.

    Reads the ``.pvd`` series when there is one, else the USD stage (``NAME.usda``); a source is a path
    (VTK) or a ``(stage path, time code)`` pair (USD), loaded by :func:`load_mesh`. When walls move, the
    boundary source is a list, one per frame.
    """
    directory = pathlib.Path(directory)
    pvds = sorted(directory.glob("*.pvd"))
    info = json.loads((directory / "run.json").read_text()) if (directory / "run.json").exists() else {}
    if not pvds:
        stages = sorted(directory.glob("*.usda"))
        if not stages:
            raise RenderError(f"{directory}: no .pvd series or .usda stage here")
        return _read_stage(stages[0], info)
    pvd = pvds[0]
    try:
        sets = ET.parse(pvd).getroot().findall("./Collection/DataSet")
    except ET.ParseError as err:
        raise RenderError(f"{pvd}: not a readable series ({err})") from None
    frames = [(float(d.get("timestep")), directory / d.get("file")) for d in sets]
    if not frames:
        raise RenderError(f"{pvd}: the series has no frames")
    name = pvd.stem
    boundary = directory / f"{name}_boundary.vtp"
    walls = directory / f"{name}_walls.pvd"
    if walls.exists():  # walls that move: their own series, frame for frame
        sets = ET.parse(walls).getroot().findall("./Collection/DataSet")
        moving = [directory / d.get("file") for d in sets]
        if len(moving) == len(frames):
            return name, frames, moving, info
    return name, frames, boundary if boundary.exists() else None, info


def _read_stage(path, info):
    from pxr import Usd

    stage = Usd.Stage.Open(str(path))
    if not stage or not stage.GetPrimAtPath("/World/Fluid"):
        raise RenderError(f"{path}: not a warp_sph stage (no /World/Fluid)")
    tcps = stage.GetTimeCodesPerSecond()
    first, last = int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode())
    frames = [(k / tcps, (path, k)) for k in range(first, last + 1)]
    prim = stage.GetPrimAtPath("/World/Boundary")
    boundary = (path, None) if prim else None
    if prim and Usd.ClipsAPI(prim).GetClipTemplateAssetPath():  # walls that move: points per time code
        boundary = [(path, k, "/World/Boundary") for k in range(first, last + 1)]
    return path.stem, frames, boundary, info


def load_mesh(pv, source):
    """A pyvista PolyData of one frame (or of the boundary) from a VTK path, a USD (stage, time) pair (the
    fluid at a time code; the boundary with time None), or a (stage, time, prim) triple (moving walls)."""
    if not isinstance(source, tuple):
        return pv.read(source)
    from pxr import Usd, UsdGeom

    if len(source) == 3:
        path, time, prim_path = source
        stage = Usd.Stage.Open(str(path))  # held: a prim is valid only while its stage lives
        prim = UsdGeom.Points(stage.GetPrimAtPath(prim_path))
        return pv.PolyData(np.array(prim.GetPointsAttr().Get(Usd.TimeCode(time)), dtype=np.float32))
    path, time = source
    stage = Usd.Stage.Open(str(path))
    prim = UsdGeom.Points(stage.GetPrimAtPath("/World/Fluid" if time is not None else "/World/Boundary"))
    t = Usd.TimeCode(time) if time is not None else Usd.TimeCode.Default()
    mesh = pv.PolyData(np.array(prim.GetPointsAttr().Get(t), dtype=np.float32))
    if time is not None:
        mesh["velocity"] = np.array(prim.GetVelocitiesAttr().Get(t), dtype=np.float32)
        api = UsdGeom.PrimvarsAPI(prim)
        for name in ("density", "pressure"):
            mesh[name] = np.array(api.GetPrimvar(name).Get(t), dtype=np.float32)
    return mesh


def parse_frames(spec, n):
    """Frame indices from ``a:b:step`` (Python slice syntax, any part optional) or a single index."""
    if spec is None:
        return list(range(n))
    try:
        if ":" in spec:
            parts = [int(p) if p.strip() else None for p in spec.split(":")]
            if len(parts) > 3:
                raise ValueError
            return list(range(n))[slice(*parts)]
        k = int(spec)
        return [range(n)[k]]
    except (ValueError, IndexError):
        raise RenderError(f"--frames: expected a:b:step or an index below {n}, got {spec!r}") from None


def parse_size(spec):
    try:
        w, h = (int(v) for v in spec.lower().split("x"))
        if w < 16 or h < 16 or w > 8192 or h > 8192:
            raise ValueError
        return w, h
    except ValueError:
        raise RenderError(f"--size: expected WIDTHxHEIGHT between 16 and 8192, got {spec!r}") from None


def parse_camera(spec):
    if spec in ("iso", "side", "top"):
        return spec
    try:
        v = np.array([float(c) for c in spec.split(",")])
        if v.shape != (3,) or not np.any(v):
            raise ValueError
        return v
    except ValueError:
        raise RenderError(f"--camera: expected iso, side, top or a direction x,y,z, got {spec!r}") from None


def field(mesh, color_by):
    if color_by == "speed":
        return np.linalg.norm(np.asarray(mesh["velocity"]), axis=1)
    return np.asarray(mesh[color_by])


def _surface(pv, mesh, values, dims, dp, kernel, h):
    """The fluid's free surface as a pyvista mesh carrying ``values`` interpolated on it, splatted with the
    run's own kernel and smoothing length ``h`` [m]."""
    import warp as wp

    from warp_sph import smoothing
    from warp_sph.kernels import splat
    from warp_sph.simulation import init_warp

    init_warp()
    pts = np.asarray(mesh.points, dtype=np.float32)
    k = smoothing.kernel_params(kernel, dims, h)
    spacing = 0.5 * dp
    lo = pts.min(axis=0) - 1.25 * k.support
    hi = pts.max(axis=0) + 1.25 * k.support
    if dims == 2:
        lo[2] = hi[2] = 0.0
    shape = [max(1, int(np.ceil((hi[a] - lo[a]) / spacing)) + 1) for a in range(3)]
    axes = [lo[a] + spacing * np.arange(shape[a]) for a in range(3)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3).astype(np.float32)
    device = "cpu"
    grid = wp.HashGrid(64, 64, 1 if dims == 2 else 64, device=device)
    x = wp.array(pts, dtype=wp.vec3, device=device)
    grid.build(x, k.support)
    frac = wp.zeros(len(nodes), dtype=float, device=device)
    val = wp.zeros(len(nodes), dtype=float, device=device)
    wp.launch(
        splat.splat_fraction,
        len(nodes),
        inputs=[
            grid.id,
            k,
            x,
            wp.array(values.astype(np.float32), dtype=float, device=device),
            dp**dims,
            wp.array(nodes, dtype=wp.vec3, device=device),
        ],
        outputs=[frac, val],
        device=device,
    )
    img = pv.ImageData(dimensions=shape, spacing=(spacing,) * 3, origin=lo.tolist())
    # ImageData orders points x fastest; the nodes were built x slowest (ij indexing): reorder.
    order = np.arange(len(nodes)).reshape(shape).transpose(2, 1, 0).ravel()
    img["fraction"] = frac.numpy()[order]
    img["value"] = val.numpy()[order]
    if dims == 3:
        return img.contour([0.5], scalars="fraction")
    return img.threshold(0.5, scalars="fraction")


def render(
    directory,
    to=None,
    movie=None,
    color_by="speed",
    camera="iso",
    size=(1280, 720),
    surface=False,
    frames=None,
    progress=True,
    stream=sys.stdout,
    cut=None,
):
    """Renders frames of an output directory to PNG files; returns their paths.

    Args:
        directory: A run's output directory (with a ``.pvd`` series).
        to: Directory for the PNG files (default ``DIRECTORY/render``).
        movie: Optional ``.gif`` or ``.mp4`` assembled from the PNGs: a bare file name goes into ``directory``
            (beside the run), a path is taken as given.
        color_by: ``speed``, ``pressure`` or ``density``.
        camera: ``iso``, ``side``, ``top`` or a view direction (3-vector).
        size: Image size in pixels (width, height).
        surface: Render the free surface instead of the particles.
        frames: Frame indices to render, or an ``a:b:step`` string (default: all).
        progress: Print a progress bar.
        cut: ``(axis, value)``: show only particles (fluid and walls) with that coordinate <= value [m], a
            cut-away that shows what the water hides (a paddle in a tank).
    """
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    import pyvista as pv

    stream = stream or sys.stdout

    pv.OFF_SCREEN = True
    if color_by not in UNITS:
        raise RenderError(f"--color-by: expected one of {', '.join(UNITS)}, got {color_by!r}")
    if movie is not None and pathlib.Path(movie).suffix.lower() not in (".gif", ".mp4"):
        raise RenderError(f"--movie: expected a .gif or .mp4 file name, got {movie!r}")
    name, series, boundary_path, info = read_series(directory)
    if isinstance(frames, str):
        frames = parse_frames(frames, len(series))
    picks = list(range(len(series))) if frames is None else frames
    out = pathlib.Path(to) if to else pathlib.Path(directory) / "render"
    out.mkdir(parents=True, exist_ok=True)
    dims = int(info.get("dimensions", 3))
    dp = float(info.get("particle_spacing", 0.0))
    if surface and (dp <= 0.0 or "kernel" not in info or "smoothing_length" not in info):
        raise RenderError(
            f"{directory}: run.json gives no particle_spacing, kernel and smoothing_length, which --surface needs"
        )
    meshes = {k: _cut(load_mesh(pv, series[k][1]), cut) for k in picks}
    values = {k: field(m, color_by) for k, m in meshes.items()}
    lo = min(float(v.min()) for v in values.values())
    hi = max(float(v.max()) for v in values.values())
    clim = (lo, hi if hi > lo else lo + 1.0)
    moving = isinstance(boundary_path, list)
    boundary = _cut(load_mesh(pv, boundary_path), cut) if boundary_path and not moving else None
    paths = []
    with quiet_vtk():  # no "bad X server connection" from VTK where there is no display
        for count, k in enumerate(picks, 1):
            time, _ = series[k]
            mesh = meshes[k]
            if moving:
                boundary = _cut(load_mesh(pv, boundary_path[k]), cut)
            plotter = pv.Plotter(off_screen=True, window_size=list(size))
            plotter.set_background(BACKGROUND)
            if boundary is not None:
                _add_walls(plotter, boundary)
            bar = {"title": UNITS[color_by], "color": "black", "fmt": "%.3g"}
            # In 2D the camera leaves the image's right edge free for a vertical bar (_set_camera); in 3D it sits
            # below the scene, as pyvista places it.
            bar.update(BAR_2D if dims == 2 else {"vertical": False})
            if surface:
                surf = _surface(pv, mesh, values[k], dims, dp, info["kernel"], float(info["smoothing_length"]))
                plotter.add_mesh(
                    surf, scalars="value", clim=clim, cmap="viridis", scalar_bar_args=bar, smooth_shading=True
                )
            else:
                mesh[UNITS[color_by]] = values[k]
                plotter.add_mesh(
                    mesh,
                    scalars=UNITS[color_by],
                    clim=clim,
                    cmap="viridis",
                    point_size=max(2, size[1] // 180),
                    render_points_as_spheres=True,
                    scalar_bar_args=bar,
                )
            plotter.add_text(f"{name}   t = {time:.4f} s", position="upper_left", font_size=12, color="black")
            _set_camera(plotter, camera, dims)
            path = out / f"{name}_{k:06d}.png"
            plotter.screenshot(str(path))
            plotter.close()
            paths.append(path)
            if progress:
                done = int(30 * count / len(picks))
                print(
                    f"\rrendering [{'#' * done}{'.' * (30 - done)}] {count}/{len(picks)} frames",
                    end="",
                    file=stream,
                    flush=True,
                )
    if progress:
        print(file=stream)
    if movie is not None:
        write_movie(paths, movie_path(directory, movie), fps=float(info.get("fps", 0)) or 25.0)
    return paths


def movie_path(directory, movie) -> pathlib.Path:
    """Where ``--movie`` goes: a bare file name beside the run (in its output directory), a path as given."""
    movie = pathlib.Path(movie)
    return pathlib.Path(directory) / movie if movie.parent == pathlib.Path(".") else movie


def _add_walls(plotter, walls):
    """Draws the boundary particles: the first boundary (the tank, in most scenes) in light grey, each other
    one (obstacles, paddles, meshes) in a colour of its own, so that an obstacle stands out from the tank."""
    if "body" not in walls.point_data:  # a USD stage: points only
        plotter.add_mesh(walls, color=WALL_COLOURS[0], opacity=0.3, point_size=2, render_points_as_spheres=False)
        return
    body = np.asarray(walls["body"])
    for b in np.unique(body):
        part = walls.extract_points(body == b, adjacent_cells=False, include_cells=False)
        colour = WALL_COLOURS[0] if b == 0 else WALL_COLOURS[1 + (int(b) - 1) % (len(WALL_COLOURS) - 1)]
        plotter.add_mesh(
            part, color=colour, opacity=0.3 if b == 0 else 1.0, point_size=2, render_points_as_spheres=False
        )


def _cut(mesh, cut):
    """The points of ``mesh`` with coordinate ``cut[0]`` at most ``cut[1]`` (all without a cut)."""
    if cut is None:
        return mesh
    keep = np.asarray(mesh.points)[:, cut[0]] <= cut[1]
    return mesh.extract_points(keep, adjacent_cells=False, include_cells=False) if not keep.all() else mesh


def parse_cut(spec):
    """``--cut``: ``AXIS=VALUE`` (e.g. ``y=0.25``) -> (axis index, value), or None."""
    if spec is None:
        return None
    try:
        axis, value = spec.split("=")
        return "xyz".index(axis.strip()), float(value)
    except ValueError:
        raise RenderError(f"--cut: expected AXIS=VALUE such as y=0.25, got {spec!r}") from None


def _set_camera(plotter, camera, dims):
    if dims == 2 and isinstance(camera, str):
        # Orthographic, fitted to the scene's box: a long flume fills the image's width, a tall tank its height.
        plotter.view_xy()
        plotter.enable_parallel_projection()
        plotter.reset_camera()
        x0, x1, y0, y1, _z0, _z1 = plotter.bounds
        width, height = plotter.window_size
        scale = 0.55 * max(y1 - y0, (x1 - x0) / SCENE_WIDTH_2D * height / width)
        plotter.camera.parallel_scale = scale
        # Shift the view so that the scene fills the left SCENE_WIDTH_2D of the image.
        view_width = 2.0 * scale * width / height
        shift = (0.5 - 0.5 * SCENE_WIDTH_2D) * view_width
        fx, fy, fz = plotter.camera.focal_point
        px, py, pz = plotter.camera.position
        plotter.camera.focal_point = (fx + shift, fy, fz)
        plotter.camera.position = (px + shift, py, pz)
        return
    if isinstance(camera, str):
        {"iso": plotter.view_isometric, "side": plotter.view_xz, "top": plotter.view_xy}[camera]()
    else:
        plotter.view_vector(camera)
    plotter.reset_camera()


def write_movie(paths, movie, fps=25.0):
    """Assembles PNG frames into a GIF (Pillow) or an MP4 (imageio with imageio-ffmpeg)."""
    movie = pathlib.Path(movie)
    if movie.suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.open(p).convert("P", palette=Image.Palette.ADAPTIVE) for p in paths]
        images[0].save(movie, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        return
    try:
        import imageio.v2 as imageio
    except ImportError:
        raise RenderError("--movie .mp4 needs imageio and imageio-ffmpeg: pip install -e '.[movie]'") from None
    with imageio.get_writer(movie, fps=fps, macro_block_size=1) as w:
        for p in paths:
            w.append_data(imageio.imread(p))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m warp_sph render", description="Render a run's frames to PNG.")
    p.add_argument("directory", help="output directory of a run (with a .pvd series)")
    p.add_argument("--to", help="directory for the PNG files (default: DIRECTORY/render)")
    p.add_argument("--movie", help="also assemble a .gif or .mp4 (a bare file name goes into DIRECTORY)")
    p.add_argument("--color-by", default="speed", help="speed, pressure or density")
    p.add_argument("--camera", default="iso", help="iso, side, top or a view direction x,y,z")
    p.add_argument("--size", default="1280x720", help="image size WIDTHxHEIGHT [pixels]")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--points", action="store_true", help="render particles as points (default)")
    mode.add_argument("--surface", action="store_true", help="render the free surface")
    p.add_argument("--frames", help="frames to render, a:b:step (Python slice) or one index")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--cut", help="cut-away: only particles with coordinate <= value, e.g. y=0.25")
    args = p.parse_args(argv)
    try:
        paths = render(
            args.directory,
            to=args.to,
            movie=args.movie,
            color_by=args.color_by,
            camera=parse_camera(args.camera),
            size=parse_size(args.size),
            surface=args.surface,
            frames=args.frames,
            progress=not args.quiet,
            cut=parse_cut(args.cut),
        )
    except RenderError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    movie = f"; movie {movie_path(args.directory, args.movie)}" if args.movie else ""
    print(f"{len(paths)} frame(s) rendered to {paths[0].parent}{movie}")
    return 0
