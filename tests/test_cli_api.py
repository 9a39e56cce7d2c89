"""End to end: the command line through a subprocess, the Python API, and refusal of bad scenes."""

import copy
import json

import numpy as np
import pytest
import yaml

from tests.conftest import REPO, main_cli, run_cli
from warp_sph.cli import main
from warp_sph.scene import SceneError, load_scene
from warp_sph.simulation import Simulation

TINY = {
    "name": "tiny_cli",
    "dimensions": 2,
    "particle_spacing": 0.01,
    "domain": {"min": [0.0, 0.0], "max": [0.2, 0.2]},
    "gravity": [0.0, -9.81],
    "material": {"density": 1000.0, "viscosity": 1.0e-6},
    "solver": {"kernel": "wendland_c2", "smoothing_ratio": 1.3, "cfl": 0.2},
    "fluid_blocks": [{"min": [0.0, 0.0], "max": [0.05, 0.1], "velocity": [0.0, 0.0]}],
    "boundaries": [
        {"type": "tank", "min": [0.0, 0.0], "max": [0.2, 0.2], "open_top": True},
        {"type": "box", "min": [0.15, 0.0], "max": [0.17, 0.02]},
    ],
    "time": {"end": 0.04},
    "output": {"directory": "out/tiny_cli", "fps": 50, "formats": ["vtk", "usd"]},
}


def _write(tmp_path, data, name="scene.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data) if isinstance(data, dict) else data)
    return p


def test_cli_runs_a_scene_end_to_end(tmp_path):
    scene = _write(tmp_path, TINY)
    r = run_cli(scene, "--device", "cpu", cwd=REPO)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "out" / "tiny_cli"  # relative to the scene file
    assert "frame    2/2" in r.stdout and "ETA" in r.stdout and "finished" in r.stdout
    assert sorted(p.name for p in out.glob("*.vtp")) == [
        "tiny_cli_000000.vtp",
        "tiny_cli_000001.vtp",
        "tiny_cli_000002.vtp",
        "tiny_cli_boundary.vtp",
    ]
    assert (out / "tiny_cli.usda").stat().st_size > 0
    info = json.loads((out / "run.json").read_text())
    assert info["simulated_time"] == pytest.approx(0.04) and info["status"] == "finished"
    # --out, --end-time and --format override the scene.
    r = run_cli(
        scene, "--device", "cpu", "--out", tmp_path / "o2", "--end-time", "0.02", "--format", "vtk", "--quiet", cwd=REPO
    )
    assert r.returncode == 0, r.stderr
    assert not list((tmp_path / "o2").glob("*.usd*")) and len(list((tmp_path / "o2").glob("*_0*.vtp"))) == 2
    assert json.loads((tmp_path / "o2" / "run.json").read_text())["simulated_time"] == pytest.approx(0.02)


def test_shipped_scenes_are_valid():
    for path in sorted((REPO / "scenes").glob("*.yaml")):
        scene = load_scene(path)
        assert scene.name == path.stem


def test_python_api(tmp_path):
    """The README example: load from a dict, step, run with a callback, read NumPy arrays, export."""
    from warp_sph.io.output import OutputWriter

    sim = Simulation(load_scene(TINY, base_dir=tmp_path), device="cpu")
    f0 = sim.fluid()
    assert set(f0) == {"position", "velocity", "density", "pressure"} and f0["position"].shape == (sim.n_fluid, 2)
    dt = sim.step()
    assert 0 < dt and sim.time == pytest.approx(dt) and sim.steps == 1
    frames = []
    writer = OutputWriter(tmp_path / "api", ["vtk"], sim.run_info())
    sim.run(0.02, on_frame=lambda s, k: (frames.append((k, s.time)), writer.write_frame(s.time, s.fluid())), fps=100)
    writer.close(sim.summary())
    assert [k for k, _ in frames] == [1, 2] and frames[-1][1] == pytest.approx(0.02)
    assert sim.time == pytest.approx(0.02)
    # Gravity pulls the column down: its centre of mass has fallen, mass and count are unchanged.
    f1 = sim.fluid()
    assert f1["position"][:, 1].mean() < f0["position"][:, 1].mean()
    assert len(f1["density"]) == sim.n_fluid and np.all(np.isfinite(f1["pressure"]))


def _set(data, path, value):
    d = copy.deepcopy(data)
    node = d
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = keys[-1]
    if value is DELETE:
        del node[last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return d


DELETE = object()
# (change, key path the message must name, words it must contain)
BAD = [
    (("material.viscosty", 1e-6), "material.viscosty", "did you mean 'viscosity'"),
    (("solver.kernal", "lucy"), "solver.kernal", "did you mean 'kernel'"),
    (("gravty", [0, -9.81]), "gravty", "did you mean 'gravity'"),
    (("dimensions", 4), "dimensions", "must be 2 or 3"),
    (("dimensions", DELETE), "dimensions", "must be 2 or 3"),
    (("particle_spacing", -0.01), "particle_spacing", "> 0"),
    (("particle_spacing", 0), "particle_spacing", "> 0"),
    (("particle_spacing", "small"), "particle_spacing", "must be a number"),
    (("particle_spacing", DELETE), "particle_spacing", "missing required key"),
    (("gravity", [0, -9.81, 0]), "gravity", "must have 2 components"),
    (("gravity", "down"), "gravity", "list of 2 numbers"),
    (("domain.min", [0.0]), "domain.min", "must have 2 components"),
    (("domain.max", [0.0, 0.0]), "domain.max", "greater than domain.min"),
    (("solver.kernel", "gauss"), "solver.kernel", "wendland_c2"),
    (("solver.smoothing_ratio", 9.0), "solver.smoothing_ratio", "<= 4"),
    (("solver.smoothing_ratio", 0.6), "solver.smoothing_ratio", "support radius"),
    (("solver.cfl", 0.0), "solver.cfl", "> 0"),
    (("solver.cfl", 1.5), "solver.cfl", "<= 1"),
    (("solver.viscosity_model", "sps"), "solver.viscosity_model", "artificial, laminar"),
    (("solver.sound_speed", -3.0), "solver.sound_speed", "> 0"),
    (("material.density", 0.0), "material.density", "> 0"),
    (("time.end", 0.0), "time.end", "> 0"),
    (("time.end", -1.0), "time.end", "> 0"),
    (("time", DELETE), "time", "missing required key"),
    (("output.formats", ["vtk", "obj"]), "output.formats", "unknown name 'obj'"),
    (("output.fps", 0), "output.fps", "> 0"),
    (("fluid_blocks", []), "fluid_blocks", "at least 1"),
    (("fluid_blocks.0.max", [0.05, 0.3]), "fluid_blocks[0]", "outside the domain"),
    (("fluid_blocks.0.max", [0.005, 0.1]), "fluid_blocks[0]", "smaller than one particle spacing"),
    (("fluid_blocks.0.max", [0.16, 0.1]), "fluid_blocks[0]", "overlaps the solid box boundaries[1]"),
    (("fluid_blocks.0.velocity", [1.0]), "fluid_blocks[0].velocity", "must have 2 components"),
    (("fluid_blocks.0.colour", "blue"), "fluid_blocks[0].colour", "unknown key"),
    (("boundaries.0.type", "cylinder"), "boundaries[0].type", "tank, box"),
    (("boundaries.1.open_top", True), "boundaries[1].open_top", "unknown key"),
    (("boundaries.0.open_top", "yes"), "boundaries[0].open_top", "true or false"),
    (("boundaries.0.layers", 0), "boundaries[0].layers", ">= 1"),
    (("boundaries.1.max", [0.155, 0.02]), "boundaries[1]", "thinner than one particle spacing"),
    (("boundaries.0.min", [0.01, 0.0]), "fluid_blocks[0]", "inside a wall"),
    (("periodic", ["z"]), "periodic", "does not exist in 2D"),
    (("periodic", ["x"]), "boundaries[0].type", "make the walls from boxes"),
    (("periodic", ["w"]), "periodic", "unknown name 'w'"),
    (("body_force", [1.0]), "body_force", "must have 2 components"),
    (("fluid_blocks.0.velocity_field", {"type": "vortex"}), "fluid_blocks[0].velocity_field.type", "taylor_green"),
]


@pytest.mark.parametrize("change,key_path,words", BAD, ids=[b[1] + ":" + b[2][:20] for b in BAD])
def test_bad_scene_is_refused_with_key_path(tmp_path, change, key_path, words):
    """The command line (in process: ``main_cli``) exits 2 with one line naming the file, the key path and the
    problem, and writes nothing (the scene's output directory is not created)."""
    data = _set(TINY, *change)
    scene = _write(tmp_path, data)
    r = main_cli(scene, "--device", "cpu")
    assert r.returncode == 2, r.stdout + r.stderr
    err = r.stderr
    assert err.startswith("error: ") and f"{scene}: {key_path}" in err and words in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "args,words",
    [
        (["--end-time", "0"], "--end-time: must be > 0 s"),
        (["--end-time", "-1"], "--end-time: must be > 0 s"),
        (["--end-time", "nan"], "--end-time: must be > 0 s"),
        (["--end-time", "soon"], "invalid float value"),
        (["--checkpoint-every", "0"], "--checkpoint-every: must be a time > 0"),
        (["--checkpoint-every", "-0.1"], "--checkpoint-every: must be a time > 0"),
        (["--checkpoint-every", "0f"], "--checkpoint-every: must be a time > 0"),
        (["--checkpoint-every", "xf"], "--checkpoint-every: must be a time > 0"),
        (["--format", "obj"], "--format: unknown format 'obj'"),
    ],
)
def test_bad_command_line_values_are_refused(tmp_path, args, words):
    """Bad option values: exit 2, a message naming the option and the value, nothing written."""
    scene = _write(tmp_path, TINY)
    r = main_cli(scene, "--device", "cpu", *args)
    assert r.returncode == 2 and words in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_scene_too_large_for_memory_is_refused_before_allocating(tmp_path):
    """particle_spacing 1e-7 m asks for about 1e12 particles: refused before any allocation, with the
    estimate and the memory available, exit 2, nothing written (it used to die in a NumPy MemoryError)."""
    scene = _write(tmp_path, _set(TINY, "particle_spacing", 1.0e-7))
    r = run_cli(scene, "--device", "cpu", timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"{scene}: particle_spacing: 1e-07 m gives about" in r.stderr and "GiB available" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "text,words",
    [
        ("dimensions: 2\nparticle_spacing: [0.01\n", "YAML syntax error at line 3, column 1"),
        ("", "the scene is empty"),
        ("- 1\n- 2\n", "must be a mapping"),
        ("dimensions: 2\ndimensions: 3\n", "appears twice"),
    ],
)
def test_bad_file_is_refused(tmp_path, text, words):
    scene = _write(tmp_path, text)
    r = main_cli(scene)
    assert r.returncode == 2 and words in r.stderr and str(scene) in r.stderr and "Traceback" not in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.yaml"]  # nothing written


def test_missing_file_and_directory_are_refused(tmp_path):
    r = run_cli(tmp_path / "nope.yaml", timeout=120)
    assert r.returncode == 2 and "no such file" in r.stderr
    r = run_cli(tmp_path, timeout=120)
    assert r.returncode == 2 and "is a directory" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_bad_scene_through_a_subprocess_prints_no_traceback(tmp_path):
    scene = _write(tmp_path, _set(TINY, "material.viscosty", 1e-6))
    r = run_cli(scene, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "material.viscosty: unknown key (did you mean 'viscosity'?)" in r.stderr


def test_help_scene_lists_every_key(capsys):
    assert main(["--help-scene"]) == 0
    out = capsys.readouterr().out
    for key in ("particle_spacing", "smoothing_ratio", "density_diffusion", "open_top", "formats", "[kg/m^3]"):
        assert key in out


def test_scene_error_is_a_value_error():
    with pytest.raises(SceneError, match=r"solver.cfl: must be > 0"):
        load_scene(_set(TINY, "solver.cfl", 0.0))


def test_scene_reference_document_is_current(capsys):
    assert main(["--help-scene"]) == 0
    out = capsys.readouterr().out
    doc = (REPO / "docs" / "scene_reference.md").read_text()
    assert out.strip() in doc, "regenerate docs/scene_reference.md with python -m warp_sph --help-scene"


def test_every_subpackage_is_packaged():
    """pyproject's explicit package list must name every package directory, or a wheel (non-editable
    install) silently leaves it out; warp_sph.kernels comes from kernels/ through package-dir."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "warp_sph").rglob("__init__.py")}
    found |= {"warp_sph.kernels"} if (REPO / "kernels" / "__init__.py").exists() else set()
    found |= {"warp_sph.scenes"} if (REPO / "scenes" / "__init__.py").exists() else set()
    assert found == listed
