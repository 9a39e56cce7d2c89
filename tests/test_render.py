"""Rendering and streaming output: pictures that show the fluid, movies, and flat memory over many frames."""

import numpy as np
import pytest

from tests.test_io import tiny_scene
from warp_sph.io.output import OutputWriter
from warp_sph.render import main as render_main
from warp_sph.simulation import Simulation

pytest.importorskip("pyvista")
Image = pytest.importorskip("PIL.Image")


@pytest.fixture(scope="module", params=[2, 3], ids=["2d", "3d"])
def run_dir(request, tmp_path_factory):
    """A tiny collapsing column written as VTK frames at 0, 0.01 and 0.02 s."""
    tmp = tmp_path_factory.mktemp(f"run{request.param}d")
    sim = Simulation(tiny_scene(tmp, request.param), device="cpu")
    writer = OutputWriter(tmp / "out", ["vtk"], sim.run_info())
    sim.run(on_frame=lambda s, k: writer.write_frame(s.time, s.fluid()))
    writer.close(sim.summary())
    return tmp / "out", request.param


def _pixels(path):
    return np.asarray(Image.open(path).convert("RGB"), dtype=np.int32)


def _viridis_like(img):
    """Pixels coloured like the ends of the viridis map (dark purple, yellow): fluid and colour bar."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    purple = (r < 110) & (g < 60) & (b > 60)
    yellow = (r > 180) & (g > 170) & (b < 110)
    return purple | yellow


@pytest.mark.parametrize("mode", ["--points", "--surface"])
def test_render_shows_fluid_colour_bar_and_motion(run_dir, mode, tmp_path, capsys):
    out, dims = run_dir
    to = tmp_path / "png"
    assert render_main([str(out), "--to", str(to), "--size", "320x200", mode, "--frames", "0:3:2"]) == 0
    assert "2 frame(s) rendered" in capsys.readouterr().out
    a, b = (_pixels(to / f"tiny_{k:06d}.png") for k in (0, 2))
    assert a.shape == (200, 320, 3)
    background = np.all(a == 255, axis=-1)
    assert (~background).mean() > 0.02  # not blank
    if dims == 2:
        # The vertical colour bar stands in the right strip (from 0.87 of the width), which the camera leaves
        # free: viridis colours down a tall span of it, and none of the fluid's colour in the strip before it.
        bar = _viridis_like(a[:, 278:])
        rows = np.flatnonzero(bar.any(axis=1))
        assert len(rows) > 0 and rows.max() - rows.min() > 100
        assert not _viridis_like(a[:, 262:278]).any()
    else:
        # The horizontal colour bar sits in the bottom fifth: viridis colours across a wide span of it.
        bar = _viridis_like(a[160:])
        cols = np.flatnonzero(bar.any(axis=0))
        assert len(cols) > 0 and cols.max() - cols.min() > 100
    # The column collapses between frames 0 and 2: the pictures differ.
    assert np.abs(a - b).sum(axis=-1).astype(bool).mean() > 0.001


def test_progress_bar_counts_frames(run_dir, tmp_path):
    import io

    from warp_sph.render import render

    out, _ = run_dir
    buf = io.StringIO()
    paths = render(out, to=tmp_path, size=(120, 80), frames=[0, 1], stream=buf)
    assert len(paths) == 2 and "[##############################] 2/2 frames" in buf.getvalue()


def test_gif_movie_and_camera_options(run_dir, tmp_path):
    out, dims = run_dir
    movie = tmp_path / "m.gif"
    args = [
        str(out),
        "--to",
        str(tmp_path / "png"),
        "--size",
        "160x100",
        "--movie",
        str(movie),
        "--quiet",
        "--color-by",
        "pressure",
        "--camera",
        "1,-2,1" if dims == 3 else "top",
    ]
    assert render_main(args) == 0
    with Image.open(movie) as gif:
        assert gif.n_frames == 3


@pytest.mark.parametrize(
    "args,words",
    [
        (["--color-by", "vorticity"], "--color-by"),
        (["--size", "big"], "--size"),
        (["--frames", "9"], "--frames"),
        (["--camera", "0,0"], "--camera"),
        (["--movie", "a.avi"], "--movie"),
    ],
)
def test_bad_render_arguments(run_dir, tmp_path, capsys, args, words):
    out, _ = run_dir
    assert render_main([str(out), "--to", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and words in err


def test_obstacles_stand_out_from_the_tank_and_render_prints_nothing_of_vtk(tmp_path, capfd, monkeypatch):
    """A box in the tank is drawn in its own colour (WALL_COLOURS[1]), not the tank's grey; VTK's messages (no
    X server) stay off the terminal; a bare --movie name lands in the run's directory, not the current one."""
    from tests.test_io import tiny_scene
    from warp_sph.render import WALL_COLOURS

    scene = tiny_scene(tmp_path)
    scene.boundaries.append(
        type(scene.boundaries[0])(
            **dict(vars(scene.boundaries[0]), type="box", name="box", min=[0.12, 0.0], max=[0.16, 0.04], open_top=False)
        )
    )
    sim = Simulation(scene, device="cpu")
    out = tmp_path / "out"
    writer = OutputWriter(out, ["vtk"], sim.run_info())
    writer.write_frame(sim.time, sim.fluid())
    writer.close(sim.summary())
    monkeypatch.chdir(tmp_path)
    capfd.readouterr()
    assert render_main([str(out), "--to", str(tmp_path / "png"), "--size", "320x200", "--movie", "m.gif"]) == 0
    err = capfd.readouterr().err
    assert err == "", err
    assert (out / "m.gif").exists() and not (tmp_path / "m.gif").exists()
    img = _pixels(tmp_path / "png" / "tiny_000000.png")
    brown = np.array([int(WALL_COLOURS[1][i : i + 2], 16) for i in (1, 3, 5)])
    assert (np.abs(img - brown).sum(axis=-1) < 60).sum() > 20


def test_render_without_series_is_refused(tmp_path, capsys):
    assert render_main([str(tmp_path)]) == 2
    assert "no .pvd series or .usda stage" in capsys.readouterr().err


def test_render_reads_the_usd_stage_like_the_vtk_series(tmp_path):
    """A run written as USD only renders the same pictures as the same run written as VTK."""
    pytest.importorskip("pxr")
    pics = {}
    for fmt in ("vtk", "usd"):
        sim = Simulation(tiny_scene(tmp_path / fmt, 2), device="cpu")
        writer = OutputWriter(tmp_path / fmt / "out", [fmt], sim.run_info())
        sim.run(on_frame=lambda s, k, w=writer: w.write_frame(s.time, s.fluid()))
        writer.close(sim.summary())
        assert (
            render_main(
                [
                    str(tmp_path / fmt / "out"),
                    "--to",
                    str(tmp_path / f"png_{fmt}"),
                    "--size",
                    "200x120",
                    "--quiet",
                    "--frames",
                    "2",
                ]
            )
            == 0
        )
        pics[fmt] = _pixels(tmp_path / f"png_{fmt}" / "tiny_000002.png")
    assert np.abs(pics["vtk"] - pics["usd"]).mean() < 1.0


def _rss_mib():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


@pytest.mark.skipif(not __import__("os").path.exists("/proc/self/statm"), reason="needs /proc")
def test_exporters_stream_memory_stays_flat(tmp_path):
    """200 frames of 20k particles through both exporters: were frames kept in memory, the process would
    grow by about 150 x 20k x 44 B = 130 MiB between frame 50 and frame 200; streaming keeps it flat."""
    sim = Simulation(
        {
            "dimensions": 2,
            "particle_spacing": 0.005,
            "domain": {"min": [0.0, 0.0], "max": [1.0, 1.0]},
            "gravity": [0.0, -9.81],
            "fluid_blocks": [{"min": [0.0, 0.0], "max": [1.0, 0.5]}],
            "time": {"end": 1.0},
            "output": {"fps": 100},
        },
        device="cpu",
    )
    assert sim.n_fluid == 20000
    writer = OutputWriter(tmp_path / "out", ["vtk", "usd"], sim.run_info())
    rss = {}
    for k in range(200):
        sim.time = k / 100.0
        writer.write_frame(sim.time, sim.fluid())
        if k in (50, 199):
            rss[k] = _rss_mib()
    writer.close(sim.summary())
    assert rss[199] - rss[50] < 25.0, rss


def test_mp4_movie(run_dir, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    out, _ = run_dir
    movie = tmp_path / "m.mp4"
    assert (
        render_main([str(out), "--to", str(tmp_path / "png"), "--size", "160x96", "--movie", str(movie), "--quiet"])
        == 0
    )
    assert movie.stat().st_size > 0


def test_cut_keeps_the_particles_on_one_side():
    """``--cut y=0.25`` keeps the points with y <= 0.25 (a cut-away view); a malformed cut is refused."""
    import numpy as np
    import pyvista as pv

    from warp_sph.render import RenderError, _cut, parse_cut

    assert parse_cut("y=0.25") == (1, 0.25) and parse_cut(None) is None
    with pytest.raises(RenderError, match="--cut: expected AXIS=VALUE"):
        parse_cut("w=1")
    pts = np.array([[0.0, 0.1, 0.0], [0.0, 0.3, 0.0], [1.0, 0.25, 2.0]], dtype=np.float32)
    kept = np.asarray(_cut(pv.PolyData(pts), (1, 0.25)).points)
    assert kept.tolist() == [pts[0].tolist(), pts[2].tolist()]
