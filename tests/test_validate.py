"""The validate command: runs a case, prints each metric against its target, writes CSV and PNG."""

import csv

import pytest

from warp_sph.validate import main


def test_validate_poiseuille_writes_numbers_and_plot(tmp_path, capsys):
    status = main(["poiseuille_2d", "--device", "cpu", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    # At L/20 the transient at t = 0.1 s meets its 2 % target (measured 0.95 %); the steady profile
    # misses the 1 % target (measured 3.7 %), so the command reports a failure.
    assert "profile L2 error / v0 at t = 0.1 s: 0.0" in out and "(target 0.02) PASS" in out
    assert "at t = 1 s" in out and status == 1
    with open(tmp_path / "poiseuille_2d_20.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * 190 and set(rows[0]) == {"quantity", "x", "reference", "warp_sph"}
    pytest.importorskip("matplotlib")
    assert (tmp_path / "poiseuille_2d_20.png").stat().st_size > 10_000


def test_validate_rejects_bad_arguments(capsys):
    with pytest.raises(SystemExit):
        main(["no_such_case"])
    assert main(["poiseuille_2d", "--resolution", "2"]) == 2
