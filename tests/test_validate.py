"""The validate command: runs a case, prints each metric against its target, writes CSV and PNG."""

import csv
import math

import numpy as np
import pytest

from warp_sph.validate import main


def test_validate_poiseuille_writes_numbers_and_plot(tmp_path, capsys):
    status = main(["poiseuille_2d", "--device", "cpu", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    # At L/20 every target is met (measured 0.41 %, 0.56 % and 0.79 % against 2 %, 2 % and 1 %).
    assert "profile L2 error / v0 at t = 0.1 s: 0.0" in out and "(target 0.02) PASS" in out
    assert "at t = 1 s" in out and "FAIL" not in out and status == 0
    with open(tmp_path / "poiseuille_2d_20.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * 200 and set(rows[0]) == {"quantity", "x", "reference", "warp_sph"}
    pytest.importorskip("matplotlib")
    assert (tmp_path / "poiseuille_2d_20.png").stat().st_size > 10_000


def test_validate_rejects_bad_arguments(capsys):
    with pytest.raises(SystemExit):
        main(["no_such_case"])
    assert main(["poiseuille_2d", "--resolution", "2"]) == 2


def test_validate_convergence_tabulates_three_resolutions(tmp_path, capsys):
    """--convergence runs half, one and two times the resolution and writes one row per metric and run: Poiseuille
    at 5, 10 and 20 particles across, whose profile error falls with each doubling (measured about 4x, second
    order: 0.061, 0.016, 0.0041 at 0.1 s)."""
    status = main(["poiseuille_2d", "--device", "cpu", "--resolution", "10", "--convergence", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    with open(tmp_path / "poiseuille_2d_convergence.csv") as f:
        rows = list(csv.DictReader(f))
    assert {r["resolution"] for r in rows} == {"5", "10", "20"} and len(rows) == 9
    assert "convergence of poiseuille_2d" in out and status in (0, 1)
    for metric in {r["metric"] for r in rows}:
        err = [float(r["value"]) for r in sorted(rows, key=lambda r: int(r["resolution"])) if r["metric"] == metric]
        assert err[0] > 2.0 * err[1] > 4.0 * err[2], (metric, err)  # at least first order
    assert main(["taylor_green_2d", "--resolution", "6", "--convergence"]) == 2
    # A resolution the case's geometry cannot take is refused with the scene's message, not a traceback.
    assert main(["taylor_green_2d", "--device", "cpu", "--resolution", "5", "--out", str(tmp_path)]) == 2
    assert "period" in capsys.readouterr().err


def test_installed_package_validates_from_any_directory(tmp_path):
    """A plain (non-editable) install carries the scenes and reference data it needs: `validate` runs from an
    unrelated directory with only the installed package on the path (the checkout is not importable there)."""
    import subprocess
    import sys

    from tests.conftest import CLI_ENV, REPO

    site = tmp_path / "site"
    r = subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(REPO)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert (site / "warp_sph" / "scenes" / "dam_break_2d.yaml").exists()
    assert (site / "warp_sph" / "data" / "martin_moyce_1952_front_n2_2.csv").exists()
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = dict(CLI_ENV, PYTHONPATH=str(site))
    r = subprocess.run(
        [sys.executable, "-m", "warp_sph", "validate", "dam_break_2d", "--resolution", "4", "--device", "cpu"],
        capture_output=True,
        text=True,
        cwd=work,
        env=env,
        timeout=600,
    )
    assert "front Z(T)" in r.stdout and r.returncode in (0, 1), r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    assert (
        str(site)
        in subprocess.run(
            [sys.executable, "-c", "import warp_sph; print(warp_sph.__file__)"],
            capture_output=True,
            text=True,
            cwd=work,
            env=env,
        ).stdout
    )
    assert (work / "validation" / "dam_break_2d" / "dam_break_2d_4.csv").exists()


def test_wave_metrics_read_height_and_wavelength_of_a_known_wave():
    """The wave maker's analysis on an exact progressive wave eta = H/2 sin(k x - omega t) at three probes,
    arriving as the theory's group velocity says: it reads back the theory's height and wavelength (to the
    sampling: 1e-3) and flags a wave 10 % too high."""
    from warp_sph.validate import wave_metrics, wave_theory

    depth, period, stroke = 0.3, 1.0, 0.0231
    k, length, height, group = wave_theory(depth, period, stroke)
    assert k * math.tanh(k * depth) * 9.81 == pytest.approx((2 * math.pi / period) ** 2, rel=1e-12)
    t = np.arange(0.0, 10.0, 0.01)
    positions = {"a": 2.0 * length, "b": 2.5 * length, "c": 3.0 * length}
    for scale, ok in ((1.0, True), (1.1, False)):
        series = {
            n: depth + scale * height / 2 * np.sin(k * x - 2 * math.pi * t / period) for n, x in positions.items()
        }
        _rows, metrics = wave_metrics(t, series, positions, depth, period, stroke, 10.0)
        heights = [m[1] for m in metrics[:3]]
        assert all((h < 1e-3) == ok for h in heights), metrics
        assert metrics[3][1] < 1e-3, metrics


def test_validate_without_a_case_runs_the_quick_cases_and_names_the_rest(tmp_path, monkeypatch, capsys):
    """On the CPU, cases slower than QUICK_CPU_SECONDS are named with their time and not run; the quick ones
    run and a summary line closes (poiseuille_2d at L/8 here, so that the test is quick)."""
    from warp_sph import validate

    cases = {"poiseuille_2d": (validate.poiseuille_2d, 8, 4), "spheric2_3d": (validate.spheric2_3d, 25, 1200)}
    monkeypatch.setattr(validate, "CASES", cases)
    status = validate.main(["--device", "cpu", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert status in (0, 1)
    assert "not run here: spheric2_3d (about 20 min" in out and "--device cuda:0" in out
    assert "summary: poiseuille_2d " in out and (tmp_path / "poiseuille_2d" / "poiseuille_2d_8.csv").exists()
