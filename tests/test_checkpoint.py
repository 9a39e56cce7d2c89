"""Runs that stop safely and resume: checkpoints, bit-for-bit restart, determinism, killed runs, --check."""

import json
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest
import yaml

from tests.conftest import CLI_ENV, run_cli
from tests.test_cli_api import TINY, _set


def _cli(*args, timeout=300):
    return run_cli(*args, "--device", "cpu", "--quiet", timeout=timeout)


def _scene(tmp_path, **changes):
    data = _set(TINY, "output.formats", ["vtk", "usd"])
    data = _set(data, "time.end", 0.06)
    for k, v in changes.items():
        data = _set(data, k.replace("__", "."), v)
    p = tmp_path / "scene.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _frames(out):
    return [
        (float(d.get("timestep")), d.get("file"))
        for d in ET.parse(out / "tiny_cli.pvd").getroot().findall("./Collection/DataSet")
    ]


@pytest.mark.parametrize(
    "solver",
    [{"integrator": "symplectic"}, {"integrator": "verlet"}, {"scheme": "dfsph"}],
    ids=["symplectic", "verlet", "dfsph"],
)
def test_resumed_run_equals_uninterrupted_run_bit_for_bit(tmp_path, solver):
    """A run stopped at a checkpoint and resumed writes the frames of the uninterrupted run, byte for byte
    (DFSPH's warm start, the last step's stiffness, travels in the checkpoint)."""
    scene = _scene(tmp_path, solver=dict(TINY["solver"], **solver))
    full, part = tmp_path / "full", tmp_path / "part"
    assert _cli(scene, "--out", full).returncode == 0
    r = _cli(scene, "--out", part, "--end-time", 0.04, "--checkpoint-every", "1f")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (part / "checkpoints").iterdir()) == [
        "checkpoint_000001.npz",
        "checkpoint_000002.npz",
    ]
    r = _cli("--resume", part, "--end-time", 0.06)
    assert r.returncode == 0, r.stderr
    assert _frames(part) == _frames(full) and len(_frames(full)) == 4
    for _, fname in _frames(full):
        assert (part / fname).read_bytes() == (full / fname).read_bytes(), fname
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(part / "tiny_cli.usda"))
    assert stage.GetEndTimeCode() == 3.0
    pts = UsdGeom.Points(stage.GetPrimAtPath("/World/Fluid"))
    assert sorted(pts.GetPointsAttr().GetTimeSamples()) == [0.0, 1.0, 2.0, 3.0]
    info = json.loads((part / "run.json").read_text())
    assert info["simulated_time"] == pytest.approx(0.06) and info["frames"] == 4


def test_a_resumed_run_lists_every_frame_once_and_goes_on_checkpointing(tmp_path):
    """Run to 0.06 s with a checkpoint every 2 frames (frames 0-3 on disk, checkpoint at frame 2), resume to
    0.12 s: frames 3-6 are written again, every frame on disk is listed once and in order in the .pvd and the
    USD stage, the probe series has one row per sample time, and checkpoints continue at frames 4 and 6."""
    scene = _scene(tmp_path, probes=[{"type": "kinetic_energy"}])
    out = tmp_path / "run"
    assert _cli(scene, "--out", out, "--checkpoint-every", "2f").returncode == 0
    r = _cli("--resume", out, "--end-time", 0.12)
    assert r.returncode == 0, r.stderr
    frames = _frames(out)
    on_disk = sorted(p.name for p in out.glob("tiny_cli_[0-9]*.vtp"))
    assert [f for _, f in frames] == on_disk == [f"tiny_cli_{k:06d}.vtp" for k in range(7)]
    assert [t for t, _ in frames] == pytest.approx([0.02 * k for k in range(7)])
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(out / "tiny_cli.usda"))
    assert stage.GetEndTimeCode() == 6.0
    samples = UsdGeom.Points(stage.GetPrimAtPath("/World/Fluid")).GetPointsAttr().GetTimeSamples()
    assert sorted(samples) == [float(k) for k in range(7)]
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == [f"checkpoint_{k:06d}.npz" for k in (2, 4, 6)]
    t = [float(line.split(",")[0]) for line in (out / "probes.csv").read_text().splitlines()[1:]]
    assert t == sorted(set(t)) and t[-1] == pytest.approx(0.12)


def test_resuming_to_an_earlier_end_drops_the_frames_beyond_it(tmp_path):
    """A run to 0.1 s (frames 0-5) resumed from its checkpoint at frame 3 (0.06 s) to 0.07 s keeps frames 0-3
    and writes the final state as frame 4: frame 5 of the longer first run is left neither on disk nor in
    either index."""
    scene = _scene(tmp_path, time__end=0.1)
    out = tmp_path / "run"
    assert _cli(scene, "--out", out, "--checkpoint-every", "3f").returncode == 0
    assert _cli("--resume", out, "--end-time", 0.07).returncode == 0
    assert [t for t, _ in _frames(out)] == pytest.approx([0.0, 0.02, 0.04, 0.06, 0.07])
    assert len(list(out.glob("tiny_cli_[0-9]*.vtp"))) == 5
    assert len(list((out / "tiny_cli_frames").glob("fluid.*.usdc"))) == 5


def test_cpu_runs_are_deterministic(tmp_path):
    scene = _scene(tmp_path, output__formats=["vtk"])
    for d in ("a", "b"):
        assert _cli(scene, "--out", tmp_path / d).returncode == 0
    for _, fname in _frames(tmp_path / "a"):
        assert (tmp_path / "a" / fname).read_bytes() == (tmp_path / "b" / fname).read_bytes()


def test_resume_without_checkpoint_is_refused(tmp_path):
    r = _cli("--resume", tmp_path)
    assert r.returncode == 2 and "no checkpoint" in r.stderr and "Traceback" not in r.stderr


def test_check_prints_what_would_run_and_writes_nothing(tmp_path):
    scene = _scene(tmp_path)
    r = run_cli(scene, "--check", "--device", "cpu")
    assert r.returncode == 0, r.stderr
    for words in ("valid", "fluid", "boundary particles", "h = ", "c0 = ", "first dt = ", "MiB"):
        assert words in r.stdout
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["sigint", "sigkill"])
def test_stopped_run_leaves_a_readable_series(tmp_path, sig):
    """Stop a run mid-way: every frame the .pvd names is complete, no temporary file is left named, and
    Ctrl-C (SIGINT) also saves the USD stage and run.json with status 'interrupted' (exit 130)."""
    pv = pytest.importorskip("pyvista")
    scene = _scene(tmp_path, time__end=30.0, output__fps=200)
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "warp_sph", str(scene), "--device", "cpu", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=CLI_ENV,
        # The run must see Ctrl-C as a terminal gives it, whatever this test's own launcher ignores (a shell's
        # background job starts with SIGINT ignored, and a child inherits that).
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 120
    while time.time() < deadline:
        if (out / "tiny_cli.pvd").exists() and len(_frames(out)) >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    frames = _frames(out)
    assert len(frames) >= 3
    for _, fname in frames:
        mesh = pv.read(out / fname)
        assert mesh.n_points > 0 and "pressure" in mesh.point_data
    if sig == signal.SIGINT:
        assert proc.returncode == 130 and "interrupted at t = " in err
        assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
        from pxr import Usd, UsdGeom

        # Each frame goes to VTK, then USD: the interrupt may land between them, so the stage holds every
        # frame the series does, or all but the last, and its last frame reads back.
        stage = Usd.Stage.Open(str(out / "tiny_cli.usda"))
        end = stage.GetEndTimeCode()
        assert end >= len(frames) - 2
        points = UsdGeom.Points(stage.GetPrimAtPath("/World/Fluid")).GetPointsAttr().Get(end)
        assert len(points) > 0


def test_unwritable_output_directory_is_reported_before_the_run(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    r = _cli(_scene(tmp_path), "--out", blocker / "out")
    assert r.returncode == 2 and "cannot write to output directory" in r.stderr and "Traceback" not in r.stderr
