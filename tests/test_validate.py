"""The validate command: runs a case, prints each metric against its target, writes CSV and PNG."""

import csv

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
    """--convergence runs half, one and two times the resolution and writes one row per metric and run."""
    status = main(["taylor_green_2d", "--device", "cpu", "--resolution", "20", "--convergence", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    with open(tmp_path / "taylor_green_2d_convergence.csv") as f:
        rows = list(csv.DictReader(f))
    assert {r["resolution"] for r in rows} == {"10", "20", "40"} and len(rows) == 9
    assert "convergence of taylor_green_2d" in out and status in (0, 1)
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
