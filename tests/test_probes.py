"""Probes streamed to probes.csv: hydrostatic pressure, free-surface height, front, energy, mass."""

import csv

import numpy as np
import pytest

from warp_sph.probes import ProbeWriter
from warp_sph.scene import load_scene
from warp_sph.simulation import Simulation

G, RHO0, H, DP = 9.81, 1000.0, 0.2, 0.01


def test_probes_in_still_water(tmp_path, device):
    """Still water of depth H = 0.2 m at dp = H/20, sampled for 1 s (10 samples). References: hydrostatics
    p = rho0 g (H - y); the surface at y = H; front = the tank's inside wall; constant mass; kinetic energy
    and max speed small against rho0 g H per unit volume and sqrt(g H). Pressure within 4 % of rho0 g H
    (measured 1-3 %: the column's acoustic oscillation), height within one dp."""
    scene = load_scene(
        {
            "dimensions": 2,
            "particle_spacing": DP,
            "gravity": [0.0, -G],
            "domain": {"min": [0.0, 0.0], "max": [0.2, 0.4]},
            "fluid_blocks": [{"min": [0.0, 0.0], "max": [0.2, H]}],
            "boundaries": [{"type": "tank", "min": [0.0, 0.0], "max": [0.2, 0.4], "open_top": True}],
            "probes": [
                {"type": "pressure", "point": [0.1, 0.05]},
                {"type": "pressure", "point": [0.1, 0.15]},
                {"type": "pressure", "point": [0.1, 0.35], "name": "dry"},
                {"type": "height", "position": [0.1, 0.0]},
                {"type": "front", "axis": "x"},
                {"type": "kinetic_energy"},
                {"type": "mass"},
                {"type": "max_velocity"},
            ],
            "time": {"end": 1.0},
            "output": {"fps": 2, "probe_fps": 10},
        }
    )
    sim = Simulation(scene, device=device)
    writer = ProbeWriter(sim, tmp_path)
    sim.run(on_sample=writer)
    writer.close()
    with open(tmp_path / "probes.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == [
        "time",
        "pressure_0",
        "pressure_1",
        "dry",
        "height_0",
        "front_x",
        "kinetic_energy",
        "mass",
        "max_velocity",
    ]
    t = np.array([float(r["time"]) for r in rows])
    np.testing.assert_allclose(t, np.arange(11) / 10.0, atol=1e-12)
    late = [r for r in rows if float(r["time"]) >= 0.5]
    for r in late:
        for key, y in (("pressure_0", 0.05), ("pressure_1", 0.15)):
            assert abs(float(r[key]) - RHO0 * G * (H - y)) < 0.04 * RHO0 * G * H, (key, r[key])
        assert r["dry"] == ""  # no fluid within the kernel support there
        assert abs(float(r["height_0"]) - H) < DP
        assert 0.19 < float(r["front_x"]) < 0.2
        assert float(r["max_velocity"]) < 0.05 * np.sqrt(G * H)
        assert float(r["kinetic_energy"]) < 1e-3 * RHO0 * G * H * (0.2 * H)
    assert len({r["mass"] for r in rows}) == 1
    assert float(rows[0]["mass"]) == pytest.approx(RHO0 * 0.2 * H, rel=1e-6)
