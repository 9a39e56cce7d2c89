"""Probes streamed to probes.csv: hydrostatic pressure, free-surface height, front, energy, mass."""

import csv

import numpy as np
import pytest

from warp_sph.probes import Probes, ProbeWriter, _Filter
from warp_sph.scene import load_scene
from warp_sph.simulation import Simulation

G, RHO0, H, DP = 9.81, 1000.0, 0.2, 0.01


def test_probes_in_still_water(tmp_path, device):
    """Still water of depth H = 0.2 m at dp = H/20, sampled every 0.1 s to 0.7 s (from 0.5 s on judged).
    References: hydrostatics p = rho0 g (H - y); the surface at y = H; front = the tank's inside wall; constant
    mass; kinetic energy and max speed small against rho0 g H per unit volume and sqrt(g H). Pressure within 4 %
    of rho0 g H (measured 1-3 %: the column's acoustic oscillation), height within one dp."""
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
            "time": {"end": 0.7},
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
    np.testing.assert_allclose(t, np.arange(8) / 10.0, atol=1e-12)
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


def _tank(probes, blocks=None):
    return load_scene(
        {
            "dimensions": 2,
            "particle_spacing": DP,
            "gravity": [0.0, -G],
            "domain": {"min": [0.0, 0.0], "max": [0.4, 0.4]},
            "solver": {"expected_max_speed": float(np.sqrt(G * H))},
            "fluid_blocks": blocks or [{"min": [0.0, 0.0], "max": [0.4, H]}],
            "boundaries": [{"type": "tank", "min": [0.0, 0.0], "max": [0.4, 0.4], "open_top": True}],
            "probes": probes,
            "time": {"end": 1.0},
        }
    )


def test_wall_sensor_reads_the_hydrostatic_pressure_on_the_wall(device):
    """A sensor on the tank's side wall (face x = 0, outward normal +x), 2 cm across, at y = 0.05 m in still
    water of depth H = 0.2 m: after 0.5 s it reads rho0 g (H - y) within 1 % of rho0 g H (measured 0.4 %),
    as a point probe mid-tank at the same depth does within 2 % (measured 1.0 %: the column's acoustic
    oscillation)."""
    sim = Simulation(
        _tank(
            [
                {"type": "pressure", "point": [0.0, 0.05], "normal": [1.0, 0.0], "diameter": 0.02, "name": "wall"},
                {"type": "pressure", "point": [0.2, 0.05], "name": "mid"},
            ]
        ),
        device=device,
    )
    sim.advance_to(0.5)
    probes = Probes(sim)
    wall, mid = probes.sample()
    ref = RHO0 * G * (H - 0.05)
    print(f"wall sensor {wall:.1f} Pa, mid-tank {mid:.1f} Pa, hydrostatics {ref:.1f} Pa")
    assert abs(wall - ref) < 0.01 * RHO0 * G * H
    assert abs(mid - ref) < 0.02 * RHO0 * G * H
    assert len(probes._face_points(np.array([0.0, 0.05]), np.array([1.0, 0.0]), 0.02)) == 9  # dp/4 steps


def test_probe_filters():
    """moving_average over a window of 0.01 s and a first-order lowpass with time constant 0.01 s, fed a unit
    step at t = 20 ms sampled every 1 ms: the average is 1 once the window has passed; the lowpass follows
    1 - exp(-(t - t0) / tau) exactly, with t0 = 19 ms (each sample's value is taken to hold over the interval
    that ends at it)."""
    ma, lp = _Filter("moving_average", 0.01), _Filter("lowpass", 0.01)
    t = np.arange(0, 0.05, 0.001)
    sig = np.where(t >= 0.02, 1.0, 0.0)
    out_ma = np.array([ma(ti, si) for ti, si in zip(t, sig, strict=True)])
    out_lp = np.array([lp(ti, si) for ti, si in zip(t, sig, strict=True)])
    assert out_ma[t < 0.02].max() == 0.0 and out_ma[t >= 0.0305].min() == 1.0
    assert 0.0 < out_ma[25] < 1.0
    late = t >= 0.02
    np.testing.assert_allclose(out_lp[late], 1.0 - np.exp(-(t[late] - 0.019) / 0.01), atol=1e-12)


def test_height_is_the_column_on_the_floor_not_a_splash():
    """A gauge above water 0.1 m deep with a blob of water floating above it (0.25-0.3 m, a splash): the
    height is the column's 0.1 m (within one dp), not the blob's top; a gauge over the dry floor under a
    blob reads the floor. The wire gauge (``mode: wetted``) reads the wet length of its line: 0.1 + 0.05 m
    over the water, 0.05 m under the blob alone (each within one dp: the fraction is 1/2 at a surface)."""
    blocks = [
        {"min": [0.0, 0.0], "max": [0.2, 0.1]},
        {"min": [0.05, 0.25], "max": [0.15, 0.3]},
        {"min": [0.3, 0.25], "max": [0.38, 0.3]},
    ]
    gauges = [
        {"type": "height", "position": [x, 0.0], "mode": mode} for mode in ("column", "wetted") for x in (0.1, 0.34)
    ]
    sim = Simulation(_tank(gauges, blocks), device="cpu")
    wet, dry, wire_wet, wire_dry = Probes(sim).sample()
    print(f"column {wet:.4f} {dry:.4f}, wetted {wire_wet:.4f} {wire_dry:.4f}")
    assert abs(wet - 0.1) < DP and dry == 0.0
    assert abs(wire_wet - 0.15) < DP and abs(wire_dry - 0.05) < DP


def test_wet_length_interpolates_each_crossing():
    """The wet length of a sampled line (fraction linear between samples, wet where >= 1/2): samples 0.1 m apart
    reading 1, 1, 0.75, 0.25, 0, 0.5, 1, 0 are wet over 0.2 + 0.05 (to the crossing at 0.25 of the third segment),
    then from the 1/2 sample over 0.1 + 0.05 m: 0.4 m."""
    from warp_sph.probes import wet_length

    f = np.array([1.0, 1.0, 0.75, 0.25, 0.0, 0.5, 1.0, 0.0])
    assert wet_length(f, 0.1) == pytest.approx(0.4, abs=1e-12)
    assert wet_length(np.zeros(5), 0.1) == 0.0 and wet_length(np.ones(5), 0.1) == pytest.approx(0.4)


def _walled_tank(dp, depth=0.4, width=0.4):
    """Still water of ``depth`` in a tank of three named solid boxes (floor, left, right), 3 layers thick."""
    t = 3 * dp
    return {
        "dimensions": 2,
        "particle_spacing": dp,
        "domain": {"min": [0.0, 0.0], "max": [width, 2 * depth]},
        "gravity": [0.0, -9.81],
        "solver": {"expected_max_speed": float(np.sqrt(9.81 * depth))},
        "fluid_blocks": [{"min": [0.0, 0.0], "max": [width, depth]}],
        "boundaries": [
            {"type": "box", "name": "floor", "min": [-t, -t], "max": [width + t, 0.0]},
            {"type": "box", "name": "left", "min": [-t, 0.0], "max": [0.0, 2 * depth]},
            {"type": "box", "name": "right", "min": [width, 0.0], "max": [width + t, 2 * depth]},
        ],
        "time": {"end": 1.0},
        "probes": [
            {"type": "force", "body": "right", "about": [0.0, 0.0]},
            {"type": "force", "body": "floor", "name": "bottom"},
        ],
    }


def _settled_forces(dp, end, window, device):
    sim = Simulation(load_scene(_walled_tank(dp)), device=device)
    probes = Probes(sim)
    samples = []
    while sim.time < end - 1e-9:
        sim.advance_to(min(end, sim.time + 0.01))
        if sim.time >= end - window - 1e-9:
            samples.append(probes.sample())
    return dict(zip(probes.names, np.mean(samples, axis=0), strict=True))


def test_force_probe_on_a_still_tank(device):
    """Force probes on a still tank's walls (dp = H/20, averaged over t in [0.5, 1] s): the floor carries the
    water's weight, rho g H W, within 0.2 % (measured -0.08 %); the side wall gets rho g H^2 / 2 per metre
    within 5 % (measured -3.2 %, the dynamic walls' gap at this coarse spacing) acting at H/3: its moment
    about the floor's corner, -rho g H^3 / 6, within 2 % (measured -0.9 %). The validation resolution
    (H/40) is the slow test below."""
    h, w, g, rho0 = 0.4, 0.4, 9.81, 1000.0
    f = _settled_forces(h / 20, 1.0, 0.5, device)
    weight, side, moment = rho0 * g * h * w, rho0 * g * h * h / 2, -rho0 * g * h**3 / 6
    print({k: round(v, 2) for k, v in f.items()}, f["bottom_Fy"] / -weight - 1, f["right_Fx"] / side - 1)
    assert f["bottom_Fy"] == pytest.approx(-weight, rel=2e-3)
    assert f["right_Fx"] == pytest.approx(side, rel=0.05)
    assert f["right_Mz"] == pytest.approx(moment, rel=0.02)


@pytest.mark.slow
def test_force_probe_hydrostatic_side_wall_validation():
    """The mesh walls' validation: the force on a still tank's side wall, rho g H^2 / 2 per metre, within 2 %
    after settling (dp = H/40, averaged over t in [1, 2] s): measured -1.76 % (-1.98 % over [0.5, 1] s)."""
    h, g, rho0 = 0.4, 9.81, 1000.0
    f = _settled_forces(h / 40, 2.0, 1.0, "cpu")
    print(f["right_Fx"] / (rho0 * g * h * h / 2) - 1)
    assert f["right_Fx"] == pytest.approx(rho0 * g * h * h / 2, rel=0.02)


def test_force_probe_needs_a_named_body():
    data = _walled_tank(0.02)
    data["probes"] = [{"type": "force", "body": "lid"}]
    with pytest.raises(
        ValueError, match=r"probes\[0\].body: no boundary is named 'lid' \(boundaries: floor, left, right\)"
    ):
        load_scene(data)
    data = _walled_tank(0.02)
    data["boundaries"][2]["name"] = "left"
    with pytest.raises(ValueError, match=r"boundaries\[2\].name: 'left' is already the name of boundaries\[1\]"):
        load_scene(data)


def test_height_follows_the_surface_between_samples():
    """Still water lifted by delta = 0.05 ... 0.95 dp (its particles moved up, nothing stepped): the gauge's
    height rises by delta. The line is sampled every dp/4, so without interpolating the 1/2 crossing it would
    move in steps of dp/4 (errors up to 0.25 dp); measured with it: within 0.001 dp. Bound 0.002 dp."""
    sim = Simulation(_tank([{"type": "height", "position": [0.1, 0.0]}], [{"min": [0.0, 0.0], "max": [0.2, 0.1]}]))
    x0 = sim.state.x.numpy().copy()
    fluid = sim.state.ids.numpy() < sim.n_fluid
    probes = Probes(sim)
    (base,) = probes.sample()
    errors = []
    for delta in np.arange(0.05, 1.0, 0.1) * DP:
        x = x0.copy()
        x[fluid, 1] += delta
        sim.state.x.assign(x)
        (height,) = probes.sample()
        errors.append(abs(height - base - delta) / DP)
    assert max(errors) < 0.002, errors


def test_device_probes_are_the_brute_force_sums(device):
    """The device's probe pass (``kernels.probes.sample_probes``) against NumPy over every fluid particle, on a
    3D tank 0.03 s after a dam-break-like release (so densities and velocities vary): each height sample's
    volume fraction sum_j V_j W(x_s - x_j), each pressure probe's Shepard value sum V W p / sum V W (a wall
    sensor with a disc face, and a point), front, kinetic energy, mass and max speed. The sums are fixed
    point (2^-40 of a fraction, 2^-20 Pa) over float32 distances and kernel values, so they agree to about
    float32's rounding, bounded at about twice the measured: fractions 1e-5 relative plus 4e-9 absolute (measured
    6.4e-6 relative where a fraction exceeds 1e-3, near the kernel's edge, and 3.3e-9 absolute below; the worst
    sample uses 0.41-0.49 of the bound); pressures 1e-7 (3.9e-8); the float64 sums of v.v 1e-12 (their order
    differs: state order against NumPy's id order)."""
    from warp_sph.smoothing import kernel_params, kernel_values

    dp = 0.02
    scene = load_scene(
        {
            "dimensions": 3,
            "particle_spacing": dp,
            "gravity": [0.0, 0.0, -G],
            "domain": {"min": [0.0, 0.0, 0.0], "max": [0.4, 0.2, 0.3]},
            "fluid_blocks": [{"min": [0.0, 0.0, 0.0], "max": [0.16, 0.2, 0.2]}],
            "boundaries": [{"type": "tank", "min": [0.0, 0.0, 0.0], "max": [0.4, 0.2, 0.3], "open_top": True}],
            "probes": [
                {"type": "height", "position": [0.05, 0.1, 0.0]},
                {"type": "height", "position": [0.15, 0.1, 0.0]},
                {"type": "pressure", "point": [0.0, 0.1, 0.05], "normal": [1.0, 0.0, 0.0], "diameter": 0.03},
                {"type": "pressure", "point": [0.08, 0.1, 0.1]},
                {"type": "front", "axis": "x"},
                {"type": "kinetic_energy"},
                {"type": "mass"},
                {"type": "max_velocity"},
            ],
            "time": {"end": 0.03},
        }
    )
    sim = Simulation(scene, device=device)
    sim.advance_to(0.03)
    probes = Probes(sim)
    sums, _ = probes._evaluate()
    values = dict(zip(probes.names, probes.sample(), strict=True))
    m = sim.model
    f = sim.fluid()
    x, v = f["position"].astype(np.float64), f["velocity"].astype(np.float64)
    vol = m.mass / f["density"].astype(np.float64)
    kernel = kernel_params(scene.solver.kernel, 3, m.h)

    def brute(points):
        r = np.linalg.norm(points[:, None, :] - x[None, :, :], axis=2)
        w = kernel_values(kernel, r, sim.device).reshape(r.shape)
        return w @ vol, w @ (vol * f["pressure"])

    for k, (first, count) in probes._lines.items():
        foot = np.array(scene.probes[k].position, dtype=np.float64)
        points = np.repeat(foot[None, :], count, axis=0)
        points[:, 2] = probes._line_ys
        fraction, _ = brute(points)
        assert fraction.max() > 0.5  # the line crosses water
        np.testing.assert_allclose(sums[first : first + count, 0], fraction, rtol=1e-5, atol=4e-9)
    for k, (_, _, hydro) in probes._groups.items():
        read, _ = probes._read_points(scene.probes[k])
        weight, weighted = brute(read)
        assert values[probes.names[k]] == pytest.approx(np.mean(weighted / weight + hydro), rel=1e-7)
    assert values["front_x"] == x[:, 0].max()
    assert values["kinetic_energy"] == pytest.approx(0.5 * m.mass * np.sum(v * v), rel=1e-12)
    assert values["mass"] == m.mass * len(x)
    assert values["max_velocity"] == pytest.approx(np.sqrt(np.max(np.sum(v * v, axis=1))), rel=1e-12)
