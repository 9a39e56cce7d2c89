"""What a new user meets first: quiet start-up, help, the final frame, rates, surface rendering, a clean tree."""

import json
import re
import subprocess

import numpy as np
import pytest

from tests.conftest import REPO, run_cli
from tests.test_cli_api import TINY, _set, _write
from warp_sph.io.output import OutputWriter
from warp_sph.progress import sig as _sig
from warp_sph.scene import load_scene
from warp_sph.simulation import Simulation


def test_start_up_prints_only_the_projects_lines(tmp_path):
    """No Warp banner, module-load lines or CUDA-driver warning by default; --verbose shows Warp's lines."""
    scene = _write(tmp_path, _set(TINY, "output.formats", ["vtk"]))
    r = run_cli(scene, "--device", "cpu", "--end-time", "0.02")
    assert r.returncode == 0, r.stderr
    out = "".join(ln for ln in r.stdout.splitlines(True) if not ln.startswith(("compiling Warp", "kernels compiled")))
    both = out + r.stderr
    assert "Warp " not in both and "CUDA" not in both and "Module " not in both, both
    assert out.startswith("warp_sph: tiny_cli on cpu")
    r = run_cli(scene, "--device", "cpu", "--end-time", "0.02", "--verbose")
    assert r.returncode == 0 and "Warp " in r.stdout + r.stderr


def test_a_first_run_says_that_kernels_compile(tmp_path):
    """With an empty kernel cache (a machine's first run) the run says it is compiling, then how long it took;
    with the cache filled, a second run says nothing of it."""
    scene = _write(tmp_path, _set(TINY, "output.formats", []))
    env = {"WARP_CACHE_PATH": str(tmp_path / "cache")}
    first = run_cli(scene, "--device", "cpu", "--end-time", "0.01", env=env)
    assert first.returncode == 0, first.stderr
    assert first.stdout.startswith("compiling Warp kernels for cpu") and "kernels compiled: " in first.stdout
    second = run_cli(scene, "--device", "cpu", "--end-time", "0.01", env=env)
    assert second.returncode == 0 and "compiling" not in second.stdout, second.stdout


def test_help_lists_render_and_validate():
    r = run_cli("--help")
    assert r.returncode == 0
    assert "python -m warp_sph render OUTPUT_DIR" in r.stdout and "python -m warp_sph validate CASE" in r.stdout


def test_rates_keep_significant_digits(tmp_path):
    """A slow run's rate is not rounded to 0: three significant digits."""
    assert _sig(0.49) == "0.49" and _sig(175.6) == "176" and _sig(12345.0) == "1.23e+04"
    scene = _write(tmp_path, _set(TINY, "output.formats", []))
    r = run_cli(scene, "--device", "cpu", "--end-time", "0.01")
    assert re.search(r"\(\d[\d.e+]* steps/s, ", r.stdout), r.stdout


@pytest.mark.parametrize("end,frames", [(0.05, [0.0, 0.05]), (0.25, [0.0, 0.1, 0.2, 0.25])])
def test_final_state_is_always_the_last_frame(tmp_path, end, frames):
    """A run ending between two frame times (10 fps) still writes its final state as the last frame."""
    sim = Simulation(_set(TINY, "output.fps", 10.0) | {"name": "fin"}, device="cpu")
    got = []
    sim.run(end, on_frame=lambda s, k: got.append((k, s.time)))
    assert [k for k, _ in got] == list(range(len(frames)))
    np.testing.assert_allclose([t for _, t in got], frames, atol=1e-12)
    scene = _write(tmp_path, _set(TINY, "output.fps", 10.0))
    r = run_cli(scene, "--device", "cpu", "--end-time", "0.05", "--format", "vtk")
    assert r.returncode == 0, r.stderr
    info = json.loads((tmp_path / "out" / "tiny_cli" / "run.json").read_text())
    assert info["frames"] == 2 and info["simulated_time"] == pytest.approx(0.05)


def test_surface_rendering_uses_the_runs_kernel(tmp_path, monkeypatch):
    """--surface splats with the kernel and smoothing length the run used (run.json), not a fixed one."""
    pytest.importorskip("pyvista")
    from warp_sph import render, smoothing

    data = _set(TINY, "solver", dict(TINY["solver"], kernel="cubic_spline", smoothing_ratio=1.5))
    sim = Simulation(load_scene(data, base_dir=tmp_path), device="cpu")
    writer = OutputWriter(tmp_path / "out", ["vtk"], sim.run_info())
    sim.run(0.01, on_frame=lambda s, k: writer.write_frame(s.time, s.fluid()))
    writer.close(sim.summary())
    seen = []
    real = smoothing.kernel_params
    monkeypatch.setattr(smoothing, "kernel_params", lambda name, d, h: seen.append((name, d, h)) or real(name, d, h))
    assert (
        render.main([str(tmp_path / "out"), "--to", str(tmp_path / "png"), "--surface", "--size", "64x48", "--quiet"])
        == 0
    )
    assert seen and all(s == ("cubic_spline", 2, pytest.approx(0.015)) for s in seen), seen


def test_install_leaves_the_tree_clean():
    """Build artefacts are ignored, not tracked: an install does not dirty the checkout."""
    if not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    tracked = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True).stdout.split()
    assert not [t for t in tracked if ".egg-info" in t]


def test_new_writes_a_starter_scene_that_runs(tmp_path):
    """``new`` writes a commented scene (2D and 3D) that validates and runs, with a force on its obstacle, and
    refuses to overwrite a file."""
    from warp_sph.cli import main

    for d in (2, 3):
        path = tmp_path / f"starter_{d}d.yaml"
        assert main(["new", str(path), "--dimensions", str(d)]) == 0
        text = path.read_text()
        assert text.startswith("# starter_") and "--help-scene" in text
        scene = load_scene(path)
        assert scene.dimensions == d and [b.name for b in scene.boundaries][1] == "obstacle"
    sim = Simulation(tmp_path / "starter_2d.yaml", device="cpu")
    sim.advance_to(0.02)
    assert sim.steps > 0 and not sim.escaped
    assert main(["new", str(tmp_path / "starter_2d.yaml")]) == 2


@pytest.mark.parametrize("device", ["gpu", "cuda0", "CPU"])
def test_a_misspelt_device_is_refused_with_the_spelling_warp_expects(tmp_path, device):
    from tests.conftest import main_cli

    scene = _write(tmp_path, TINY)
    r = main_cli(scene, "--device", device)
    assert r.returncode == 2 and "--device" in r.stderr and "cuda:N" in r.stderr, r.stderr
