"""Domain decomposition over MPI ranks (warp_sph.parallel): the cut, the balance, and runs on 1, 2 and 3 ranks
that must agree with one another to fp32 round-off, conserve particles and mass exactly, and resume.

The runs start ``mpiexec`` as a user does; they are skipped, with the reason, where mpi4py or mpiexec is
missing (``pip install -e '.[mpi]'`` brings both; CI installs it).
"""

import importlib.util
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
import yaml

from tests.conftest import CLI_ENV, SCENES

MPIEXEC = shutil.which("mpiexec")
HAVE_MPI = MPIEXEC is not None and importlib.util.find_spec("mpi4py") is not None
needs_mpi = pytest.mark.skipif(not HAVE_MPI, reason="needs mpi4py and mpiexec: pip install -e '.[mpi]'")

A = 0.05715  # the dam break's column width a [m]
# The decomposed dam breaks' spacing: a/10 by default (on 1, 2 and 3 ranks over 0.06 s the cuts move 14 and 27
# times, and the three runs take about 40 s), and the first resolution, a/20, in the slow suite.
SPACINGS = [pytest.param(A / 10, id="a/10"), pytest.param(A / 20, id="a/20", marks=pytest.mark.slow)]


def _cli(ranks, *args, timeout=600):
    cmd = [sys.executable, "-m", "warp_sph", *map(str, args), "--device", "cpu", "--quiet"]
    if ranks > 1:
        cmd = [MPIEXEC, "-n", str(ranks)] + cmd
    return subprocess.run(cmd, capture_output=True, text=True, env=CLI_ENV, timeout=timeout)


def _dam_break(tmp_path, spacing=A / 20, end=0.2, fps=20):
    """The shipped 2D dam break at ``spacing``, with front, mass, force, height and pressure probes, VTK frames
    at ``fps``."""
    data = yaml.safe_load((SCENES / "dam_break_2d.yaml").read_text())
    data["particle_spacing"] = spacing
    data["time"]["end"] = end
    data["output"] = {"fps": fps, "formats": ["vtk"], "probe_fps": 200}
    data["probes"] = [
        {"type": "front", "axis": "x"},
        {"type": "mass"},
        {"type": "force", "body": "boundary_0"},
        {"type": "height", "position": [0.03, 0.0], "name": "height"},
        {"type": "pressure", "point": [0.0, 0.01], "normal": [1.0, 0.0], "diameter": 0.01, "name": "wall"},
    ]
    return _scene_file(tmp_path, "scene", data)


def _probes(out):
    return np.genfromtxt(out / "probes.csv", delimiter=",", names=True)


def _scene_file(tmp_path, name, data):
    """``data`` written as the scene file ``tmp_path/NAME.yaml``."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _runs(tmp_path, scene, ranks):
    """Runs ``scene`` on each rank count of ``ranks`` into ``tmp_path/rN``; returns {N: output directory}."""
    outs = {}
    for n in ranks:
        out = tmp_path / f"r{n}"
        r = _cli(n, scene, "--out", out)
        assert r.returncode == 0, r.stderr[-3000:]
        outs[n] = out
    return outs


# --- the cut (no MPI needed) -----------------------------------------------------------------------------


def _model(spacing=A / 20):
    from warp_sph.builder import build
    from warp_sph.scene import load_scene

    data = yaml.safe_load((SCENES / "dam_break_2d.yaml").read_text())
    data["particle_spacing"] = spacing
    scene = load_scene(data)
    return scene, build(scene)


def test_slabs_balance_the_weighted_count_on_cell_planes():
    from warp_sph import slabs

    scene, model = _model()
    for ranks in (2, 3, 4):
        s = slabs.decompose(model, scene, ranks, depth=2)
        assert s.axis == 0  # x, the tank's longest axis
        # Cuts on planes of one support from the grid's origin, increasing.
        k = (s.cuts.astype(np.float64) - s.origin) / s.width
        assert np.allclose(k, np.round(k), atol=1e-4) and np.all(np.diff(k) >= 1)
        fluid = np.arange(model.n) < model.n_fluid
        weights = s.weights_per_plane(model.x[:, 0], fluid)
        loads = s.loads(weights)
        assert loads.sum() == pytest.approx(weights.sum())
        # Each slab's share is within one plane interval's weight of the mean (the cut's granularity).
        assert np.abs(loads - loads.mean()).max() <= weights.max()
        owner = s.owner(model.x[:, 0])
        assert set(owner.tolist()) == set(range(ranks))
        assert s.halo == pytest.approx((2 + slabs.HALO_MARGIN) * model.support)


def test_halo_images_cover_every_neighbour_across_a_periodic_cut():
    from warp_sph import slabs

    s = slabs.Slabs(0, 0.0, 0.1, 10, np.float32([0.5]), halo=0.15, period=1.0)
    coord = np.float32([0.02, 0.3, 0.49, 0.55, 0.97])
    owner = s.owner(coord)
    assert owner.tolist() == [0, 0, 0, 1, 1]
    # Rank 0's particles seen by rank 1 (slab [0.5, 1.0) widened by 0.15): 0.49 directly, 0.02 as 1.02.
    got = {(t, sh): coord[owner == 0][m].tolist() for t, sh, m in s.halo_images(coord[owner == 0], 0)}
    assert got == {(1, 0.0): [np.float32(0.49)], (1, 1.0): [np.float32(0.02)]}
    assert s.wrap(np.float32([1.03, -0.02])).tolist() == pytest.approx([0.03, 0.98], abs=1e-6)


def test_more_ranks_than_cell_slabs_is_refused():
    from warp_sph import slabs
    from warp_sph.scene import SceneError

    scene, model = _model()
    with pytest.raises(SceneError, match=r"mpiexec -n: 1000 ranks, but the domain has only \d+ cell slabs"):
        slabs.decompose(model, scene, 1000, depth=2)


# --- runs on several ranks --------------------------------------------------------------------------------


@needs_mpi
@pytest.mark.parametrize("spacing", SPACINGS)
def test_one_two_and_three_ranks_give_the_same_dam_break(tmp_path, spacing):
    """Reference: the one-rank run. Every rank bins on the one-rank grid's own cells and sums each particle's
    neighbours in the same (cell, id) order, so 2 and 3 ranks give the one-rank run bit for bit: every probe
    sample (front, mass: no particle lost or doubled; the height and wall-pressure gauges, whose fixed-point
    sums over the gathered fluid on rank 0 are those over one rank's own state) and every particle of the last
    frame, after 0.06 s at a/10 (frames every 0.02 s) and 0.2 s at a/20."""
    coarse = spacing > A / 15
    scene = _dam_break(tmp_path, spacing, 0.06 if coarse else 0.2, fps=50 if coarse else 20)
    runs = _runs(tmp_path, scene, (1, 2, 3))
    one = _probes(runs[1])
    info1 = json.loads((runs[1] / "run.json").read_text())
    x1 = _last_frame(runs[1])
    for ranks in (2, 3):
        p = _probes(runs[ranks])
        assert len(p) == len(one) and np.array_equal(p["time"], one["time"])
        assert np.array_equal(p["front_x"], one["front_x"])  # the bound: within 1e-4 a
        assert np.array_equal(p["mass"], one["mass"])
        assert np.array_equal(p["height"], one["height"]) and np.array_equal(p["wall"], one["wall"])
        for c in ("Fx", "Fy", "Mz"):  # the fluid's force on the tank, from the ranks' own wall particles
            assert np.array_equal(p[f"boundary_0_{c}"], one[f"boundary_0_{c}"]), c
        info = json.loads((runs[ranks] / "run.json").read_text())
        assert info["ranks"] == ranks and info["steps"] == info1["steps"] and info["frames"] == info1["frames"]
        assert info["simulated_time"] == info1["simulated_time"]
        assert np.array_equal(_last_frame(runs[ranks]), x1)
    assert "ranks" not in info1


@needs_mpi
@pytest.mark.parametrize("spacing", SPACINGS)
def test_two_ranks_give_the_same_verlet_dam_break(tmp_path, spacing):
    """The Verlet scheme carries a history (v_prev, rho_prev) that the exchange moves with the particles and
    the step gathers into the output state's x and rho: 2 ranks give the one-rank run bit for bit (probes,
    steps, last frame) over 0.1 s, through exchanges of selected rows and balance checks alike."""
    data = yaml.safe_load(_dam_break(tmp_path, spacing, 0.1).read_text())
    data["solver"]["integrator"] = "verlet"
    runs = _runs(tmp_path, _scene_file(tmp_path, "verlet", data), (1, 2))
    one, two = _probes(runs[1]), _probes(runs[2])
    assert len(one) > 10 and np.array_equal(one["time"], two["time"])
    for c in ("front_x", "mass", "boundary_0_Fx", "boundary_0_Fy"):
        assert np.array_equal(one[c], two[c]), c
    info1, info2 = (json.loads((runs[n] / "run.json").read_text()) for n in (1, 2))
    assert info2["steps"] == info1["steps"] > 2 * 25  # balance checks every 25 steps happened
    assert np.array_equal(_last_frame(runs[1]), _last_frame(runs[2]))


def _last_frame(out):
    """Fluid positions of the last VTK frame, in id order (the frames are written in id order)."""
    import pyvista as pv

    frames = sorted(out.glob("dam_break_2d_0*.vtp"))
    return np.asarray(pv.read(frames[-1]).points)


@needs_mpi
@pytest.mark.parametrize("spacing", SPACINGS)
def test_a_two_rank_run_resumes_on_two_ranks_and_on_one(tmp_path, spacing):
    """A checkpoint of two ranks continues on two ranks or on one exactly as the uninterrupted run does (frames
    and checkpoints every 0.025 s, stopped at the second, resumed to 0.075 s)."""
    end, stop = 0.075, 0.05
    scene = _dam_break(tmp_path, spacing, end, fps=40)
    full, part = tmp_path / "full", tmp_path / "part"
    assert _cli(2, scene, "--out", full).returncode == 0
    r = _cli(2, scene, "--out", part, "--end-time", stop, "--checkpoint-every", "1f")
    assert r.returncode == 0, r.stderr[-3000:]
    assert (part / "checkpoints" / "checkpoint_000002.npz").exists()
    one = tmp_path / "one"
    shutil.copytree(part, one)
    for ranks, out in ((2, part), (1, one)):
        r = _cli(ranks, "--resume", out, "--end-time", end)
        assert r.returncode == 0, r.stderr[-3000:]
        a, b = _probes(full), _probes(out)
        assert np.array_equal(a["time"], b["time"])
        assert np.array_equal(a["front_x"], b["front_x"]) and np.array_equal(a["mass"], b["mass"])
        assert np.array_equal(_last_frame(out), _last_frame(full))


@needs_mpi
def test_ranks_without_gpus_are_refused_before_anything_is_written(tmp_path):
    scene = _dam_break(tmp_path)
    out = tmp_path / "out"
    cmd = [MPIEXEC, "-n", "2", sys.executable, "-m", "warp_sph", str(scene), "--out", str(out), "--device", "cuda"]
    r = subprocess.run(cmd, capture_output=True, text=True, env=CLI_ENV, timeout=300)
    assert r.returncode == 2
    assert "each rank needs a GPU of its own" in r.stderr and r.stderr.count("error:") == 1  # rank 0 speaks
    assert not out.exists()


@needs_mpi
def test_more_ranks_than_slabs_exits_2_on_rank_0(tmp_path):
    data = yaml.safe_load(_dam_break(tmp_path, spacing=A / 5).read_text())
    data["domain"]["max"] = [0.06, 0.06]  # a tank of about two supports each way: 5 cell slabs
    data["boundaries"][0]["max"] = [0.06, 0.06]
    data["fluid_blocks"][0]["max"] = [0.05, 0.05]
    path = _scene_file(tmp_path, "narrow", data)
    out = tmp_path / "out"
    r = _cli(8, path, "--out", out, timeout=300)
    assert r.returncode == 2, r.stderr[-2000:]
    assert "mpiexec -n: 8 ranks, but the domain has only" in r.stderr and r.stderr.count("error:") == 1
    assert not out.exists()


@needs_mpi
def test_a_domain_periodic_along_every_axis_is_cut_across_its_period(tmp_path):
    """The Taylor-Green box, periodic in x and y, cut along x: rank 0 sees rank 1's particles across the seam
    as images shifted by the period. The shift rounds differently from the one-rank run's nearest image,
    so this agrees to fp32 round-off, not bit for bit: after 0.02 s (14 steps) positions and velocities
    within 1e-6 (measured 1.2e-7 m, 3.9e-7 m/s; a coarse vortex with shifting amplifies any 1e-7
    perturbation to 1e-2 by 0.15 s, so longer runs compare nothing but chaos)."""
    import pyvista as pv

    data = yaml.safe_load((SCENES / "taylor_green_2d.yaml").read_text())
    data["particle_spacing"] = 0.04
    data["time"]["end"] = 0.02
    data["output"] = {"fps": 50, "formats": ["vtk"]}
    last = {}
    for ranks, out in _runs(tmp_path, _scene_file(tmp_path, "tg", data), (1, 2)).items():
        frame = pv.read(sorted(out.glob("taylor_green_2d_0*.vtp"))[-1])
        last[ranks] = (np.asarray(frame.points), np.asarray(frame["velocity"]))
    info = json.loads((tmp_path / "r2" / "run.json").read_text())
    assert info["cut_axis"] == "x"
    dx = last[1][0] - last[2][0]
    dx -= np.round(dx)  # the unit box's period
    assert np.abs(dx).max() < 1e-6 and np.abs(last[1][1] - last[2][1]).max() < 1e-6


@needs_mpi
def test_escaped_particles_on_two_ranks_as_on_one(tmp_path):
    """A particle thrown out of the open tank on 2 ranks: removed once, with the same last state in
    escaped.csv as on one rank; above stop.escaped_fraction every rank stops together (exit 1, one message,
    no traceback, no hang)."""
    from tests.test_options_failures import _thrown

    rows = {}
    for ranks in (1, 2):
        scene = _scene_file(tmp_path, f"thrown{ranks}", _thrown(0.05))
        out = tmp_path / f"o{ranks}"
        r = _cli(ranks, scene, "--out", out)
        assert r.returncode == 0, r.stderr[-3000:]
        assert r.stderr.count("1 fluid particle(s) left the domain and were removed") == 1
        assert json.loads((out / "run.json").read_text())["escaped"] == 1
        rows[ranks] = (out / "escaped.csv").read_text()
    assert rows[1] == rows[2]
    scene = _scene_file(tmp_path, "stop", _thrown(0.01))
    r = _cli(2, scene, "--out", tmp_path / "stop", timeout=300)
    assert r.returncode == 1 and r.stderr.count("more than stop.escaped_fraction = 0.01") == 1, r.stderr[-3000:]
    assert "Traceback" not in r.stderr


@needs_mpi
def test_a_moving_paddle_on_two_ranks_as_on_one(tmp_path):
    """A paddle oscillating in a flume (sinusoid, Adami walls: the wall's own acceleration in their
    pressure), cut across by 2 ranks: fluid frames, the walls' frames and the force on the paddle are the
    one-rank run's bit for bit over 0.05 s."""
    import pyvista as pv

    data = {
        "name": "paddle",
        "dimensions": 2,
        "particle_spacing": 0.01,
        "domain": {"min": [0.0, 0.0], "max": [1.0, 0.4]},
        "gravity": [0.0, -9.81],
        "solver": {"boundary_model": "adami", "viscosity_model": "laminar", "expected_max_speed": 1.5},
        "material": {"density": 1000.0, "viscosity": 1.0e-6},
        "fluid_blocks": [
            {"min": [0.0, 0.0], "max": [0.3, 0.2]},
            {"min": [0.33, 0.0], "max": [1.0, 0.2]},
            {"min": [0.3, 0.0], "max": [0.33, 0.05]},
        ],
        "boundaries": [
            {"type": "tank", "min": [0.0, 0.0], "max": [1.0, 0.4], "open_top": True},
            {
                "type": "box",
                "name": "paddle",
                "min": [0.3, 0.05],
                "max": [0.33, 0.3],
                "motion": {"type": "sinusoid", "axis": [1.0, 0.0], "amplitude": 0.02, "period": 0.4},
            },
        ],
        "probes": [{"type": "force", "body": "paddle"}],
        "time": {"end": 0.05},
        "output": {"fps": 40, "formats": ["vtk"], "probe_fps": 400},
    }
    got = {}
    for ranks, out in _runs(tmp_path, _scene_file(tmp_path, "paddle", data), (1, 2)).items():
        fluid = [np.asarray(pv.read(f).points) for f in sorted(out.glob("paddle_0*.vtp"))]
        walls = [np.asarray(pv.read(f).points) for f in sorted(out.glob("paddle_walls_0*.vtp"))]
        got[ranks] = (fluid, walls, _probes(out))
    assert len(got[1][0]) == len(got[2][0]) == 3 and len(got[1][1]) == 3
    for a, b in zip(got[1][0] + got[1][1], got[2][0] + got[2][1], strict=True):
        assert np.array_equal(a, b)
    for c in ("paddle_Fx", "paddle_Fy", "paddle_Mz"):
        assert np.array_equal(got[1][2][c], got[2][2][c]), c
    assert np.abs(got[1][2]["paddle_Fx"]).max() > 1.0  # the paddle pushes water [N/m]
