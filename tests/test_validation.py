"""The validation cases of ``python -m warp_sph validate``, asserted: CI-sized runs by default, the cases at
their validation resolution (and convergence) under ``-m slow``.

Each test calls the same case function the command runs, so what is asserted here is what the command
reports. Tolerances are tied to the resolution and the measured value is given beside each.
"""

import numpy as np
import pytest

from warp_sph.scene import load_scene
from warp_sph.simulation import Simulation
from warp_sph.validate import CASES


def _case(name, resolution, device, out):
    """Runs a validate case; returns (sim, rows, metrics) with metrics as (name, value, target or None)."""
    sim, rows, metrics, _plots = CASES[name][0](resolution, device, out)
    return sim, rows, metrics


def _first(metrics):
    return metrics[0][1]


def test_taylor_green_decay_rate_ci(device, tmp_path):
    """Taylor-Green vortex, Re = 100, L/dp = 25 (625 particles), h = 2 dp, shifting 1.0.
    Reference: max|u| = U exp(-8 pi^2 t / Re). The decay rate's error comes from the viscous Laplacian's
    lattice and truncation error, which shrinks with dp (measured 3.0 % at L/25, 1.1 % at L/50, 0.7 % at
    L/100); bound 5 % here. Without particle shifting the vortex breaks up by t = 0.3 s (error > 200 %).
    """
    sim, _rows, metrics = _case("taylor_green_2d", 25, device, tmp_path)
    print([(m[0], round(m[1], 4)) for m in metrics])
    assert _first(metrics) < 0.05
    # Kinetic energy decays at 2b = -16 pi^2 / Re (same bound) and the particles stay in the periodic box.
    assert metrics[1][1] < 0.05
    x = sim.fluid()["position"]
    assert len(x) == 625 and x.min() >= 0.0 and x.max() < 1.0


def test_hydrostatic_tank_ci(device, tmp_path):
    """Hydrostatic tank, H = 0.4 m at dp = H/20, h = 2 dp, Adami walls. Reference: p = rho0 g (H - y)
    at y = H/4, H/2, 3H/4 (mean over 1.5-2 s, relative to rho0 g H): measured 1.3 %, 0.7 %, 0.3 %; bound
    2 % (the target holds already at this resolution). Max speed at 2 s below 5 % of sqrt(g H)
    (measured 0.5 %), kinetic energy per unit volume below 1e-5 rho0 g H (measured 6e-7), and no particle inside a wall
    (faces at x = 0, x = W, y = 0)."""
    sim, _rows, metrics = _case("hydrostatic_2d", 20, device, tmp_path)
    print([(m[0], round(m[1], 4)) for m in metrics])
    value = {name: v for name, v, _target in metrics}
    probes = [v for name, v in value.items() if name.startswith("pressure at (")]
    assert len(probes) == 3 and max(probes) < 0.02  # |p - rho0 g (H - y)| / (rho0 g H)
    assert value["max speed at 2 s / sqrt(g H)"] < 0.05
    assert value["kinetic energy per unit volume at 2 s / (rho0 g H)"] < 1.0e-5
    assert value["fluid particles inside a wall at 2 s (the tank's faces, inside a box)"] == 0
    x = sim.fluid()["position"]
    assert x[:, 0].min() > 0.0 and x[:, 0].max() < 0.4 and x[:, 1].min() > 0.0


@pytest.mark.slow  # 105 s of the default run's 10 minutes; the dp = 0.04 m validation below is slow too
def test_spheric2_writes_gauges_ci(tmp_path):
    """SPHERIC Test 2 at a very coarse dp = 0.1 m to t = 1.5 s against the MARIN experiment: the run completes
    without an escaped particle, probes.csv holds the four height gauges and the two wall sensors (filtered
    and raw) at 1 kHz, and the comparison's metrics come out as measured at this spacing (bounds about twice
    the measured error): H4, the still column's fall, within 4 cm on average (measured 2.3 cm); the front
    wets H3 inside the experiment's bracket (0.2-0.42 s; measured 0.31 s); P1's pressure rise within 0.17 s
    of the experiment's 0.396 s (measured 0.086 s late: at dp = 0.1 m the surge is 2 particles deep)."""
    import csv

    sim, _rows, metrics = _case("spheric2_3d", 10, "cpu", tmp_path)
    with open(tmp_path / "probes.csv") as f:
        rows = list(csv.DictReader(f))
    assert set(rows[0]) >= {"time", "H1", "H2", "H3", "H4", "P1", "P1_raw", "P3", "P3_raw"}
    t = np.array([float(r["time"]) for r in rows])
    assert t[-1] == pytest.approx(1.5, abs=1e-9) and len(t) == 1501
    print(metrics)

    def metric(prefix):
        return next(v for name, v, _t in metrics if name.startswith(prefix))

    assert metric("H4: mean absolute") < 0.04
    assert 0.2 <= metric("H3: arrival") <= 0.42
    assert metric("P1: impact") < 0.17
    assert len(sim.escaped) == 0 and sim.time == pytest.approx(1.5)


# --- validation resolution ----------------------------------------------------------------------------


@pytest.mark.slow
def test_taylor_green_validation_and_convergence(tmp_path):
    """Re = 100 at L/25, L/50 (the validation resolution) and L/100: the decay-rate error is within the
    2 % target at L/50 (measured 1.1 %) and shrinks with resolution (3.0 %, 1.1 %, 0.7 %)."""
    errs = [_first(_case("taylor_green_2d", n, "cpu", tmp_path)[2]) for n in (25, 50, 100)]
    print(errs)
    assert errs[1] < 0.02
    assert errs[0] > errs[1] > errs[2]


@pytest.mark.slow
def test_hydrostatic_tank_validation(tmp_path):
    """H/40 (the validation resolution): every probe within 2 % of rho0 g H (measured 1.2 %, 0.6 %, 0.2 %)."""
    _sim, _rows, metrics = _case("hydrostatic_2d", 40, "cpu", tmp_path)
    probes = [v for name, v, _t in metrics if name.startswith("pressure at (")]
    assert len(probes) == 3 and max(probes) < 0.02


@pytest.mark.slow
def test_poiseuille_finer_resolution(tmp_path):
    """L/40: the transient within 2 % at 0.1 s and 0.2 s, the steady profile within 1 % of v0."""
    _sim, _rows, metrics = _case("poiseuille_2d", 40, "cpu", tmp_path)
    print(metrics)
    errors = [v for _name, v, _t in metrics]  # L2 error / v0 at t = 0.1 s, 0.2 s and steady (1 s)
    assert errors[0] < 0.02 and errors[1] < 0.02 and errors[2] < 0.01


@pytest.mark.slow
def test_dam_break_validation_resolution(tmp_path):
    """a/40, validate's default: the front within 3 % of Koshizuka & Oka's MPS front for 0.3 < T <= 3 (measured
    2.2 %) and the residual column within 5 % of Martin & Moyce's for tau <= 1.85 (measured 3.2 %), both
    validate's targets. Against the experiment's front the simulated one leads by up to about 18 % around
    T = 1.2 (the measured surge is delayed by the gate's release, which the scene does not model), and the lead
    falls to about 9 % by T = 3. Asserted too: the lead stays below 25 % and the front speed dZ/dT over
    1.4 <= T <= 3 within 5 % of the experiment's (with c0 = 10 x the surge speed the column drains more slowly
    than the experiment's after tau = 1.85: 6.9 % high at tau = 2)."""
    _sim, rows, metrics = _case("dam_break_2d", 40, "cpu", tmp_path)
    judged = [(name, value, target) for name, value, target in metrics if target is not None]
    assert len(judged) == 2 and all(value <= target for _name, value, target in judged), judged
    front = np.array([r[1:] for r in rows if r[0] == "front"], dtype=float)
    height = np.array([r[1:] for r in rows if r[0] == "height"], dtype=float)
    rel = (front[:, 2] - front[:, 1]) / front[:, 1]
    print(metrics, rel, height)
    assert rel.max() < 0.25
    sel = front[:, 0] >= 1.4
    speed_sim = np.polyfit(front[sel, 0], front[sel, 2], 1)[0]
    speed_exp = np.polyfit(front[sel, 0], front[sel, 1], 1)[0]
    assert speed_sim == pytest.approx(speed_exp, rel=0.05)
    early = height[:, 0] <= 1.85
    assert np.all(np.abs(height[early, 2] / height[early, 1] - 1) < 0.05)


@pytest.mark.slow
def test_dam_break_walls_hold_at_a_80(tmp_path):
    """The violent case for walls: the 2D dam break at a/80 (12,800 fluid particles, dynamic boundary
    particles, c0 = 21.2 m/s) through the surge's impact on the far wall (t = 0.35 s) and the start of the
    run-up, to t = 0.38 s: no fluid particle escapes and none is inside a wall (x < 0, x > 7a, y < 0). At the
    old c0 = 10 sqrt(g 2a) (Mach 0.2 in the surge) particles crossed walls at impacts."""
    from warp_sph.references import scene_file

    scene = load_scene(scene_file("dam_break_2d"))
    scene.particle_spacing = 0.05715 / 80
    sim = Simulation(scene, device="cpu")
    sim.advance_to(0.38)
    x = sim.fluid()["position"]
    assert len(sim.escaped) == 0 and len(x) == 12800
    assert x[:, 0].min() > 0.0 and x[:, 0].max() < 0.40005 and x[:, 1].min() > 0.0


@pytest.mark.slow
def test_spheric2_validation_resolution(tmp_path):
    """SPHERIC Test 2 at dp = 0.04 m (the finest spacing whose run fits CI's budget, about 18 minutes) to
    t = 1.5 s against the MARIN experiment. Bounds about twice what was measured at this spacing (the
    2 cm target is for dp = 0.025 m): mean absolute height error H1 7 cm (measured 3.5), H2 6.5 cm
    (3.2), H3 8 cm (4.0), H4 3 cm (1.4); P1's rise within 0.09 s of the experiment's 0.396 s (measured 0.044 s
    late); no escaped particle. (With m = rho0 dp^3 instead of the lattice cell's 0.973 dp^3 it measured 3.4,
    1.8, 3.6, 1.0 cm and 0.045 s.)"""
    sim, _rows, metrics = _case("spheric2_3d", 25, "cpu", tmp_path)
    print(metrics)

    def metric(prefix):
        return next(v for name, v, _t in metrics if name.startswith(prefix))

    for gauge, bound in (("H1", 0.07), ("H2", 0.065), ("H3", 0.08), ("H4", 0.03)):
        assert metric(f"{gauge}: mean absolute") < bound, gauge
    assert metric("P1: impact") < 0.09
    assert sim.time == pytest.approx(1.5) and len(sim.escaped) == 0
