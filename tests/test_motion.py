"""Walls that move: their particles follow the prescribed motion exactly, the wall's velocity enters the
physics (start-up Couette flow against its series solution), and bad motions are refused."""

import copy
import math

import numpy as np
import pytest

from warp_sph.scene import SceneError, load_scene
from warp_sph.simulation import Simulation

H, U, NU = 1.0e-3, 2.5e-5, 1.0e-6

COUETTE = {
    "dimensions": 2,
    "particle_spacing": H / 20,
    "periodic": ["x"],
    "domain": {"min": [0.0, 0.0], "max": [5.0e-4, H]},
    "material": {"density": 1000.0, "viscosity": NU},
    "solver": {
        "kernel": "wendland_c2",
        "smoothing_ratio": 2.0,
        "viscosity_model": "laminar",
        "sound_speed": 10 * U,
        "density_diffusion": 0.1,
        "boundary_model": "adami",
    },
    "fluid_blocks": [{"min": [0.0, 0.0], "max": [5.0e-4, H]}],
    "boundaries": [
        {"type": "box", "name": "bottom", "min": [0.0, -2.0e-4], "max": [5.0e-4, 0.0]},
        {
            "type": "box",
            "name": "lid",
            "min": [0.0, H],
            "max": [5.0e-4, H + 2.0e-4],
            "motion": {"type": "translate", "velocity": [U, 0.0]},
        },
    ],
    "time": {"end": 1.0},
    "output": {"formats": []},
}


def couette(y, t, terms=200):
    """Start-up Couette flow, the lid at y = H moving at U from t = 0: u = U y / H
    - (2 U / pi) sum_n (-1)^(n+1) / n sin(n pi y / H) exp(-n^2 pi^2 nu t / H^2)."""
    n = np.arange(1, terms + 1)[:, None]
    series = (-1.0) ** (n + 1) / n * np.sin(n * np.pi * y[None, :] / H) * np.exp(-(n**2) * np.pi**2 * NU * t / H**2)
    return U * y / H - 2.0 * U / np.pi * series.sum(axis=0)


def test_couette_startup_follows_its_series(device):
    """A lid moving at U over a still layer: the velocity profile follows the series solution (the wall's
    velocity reaches the fluid through the no-slip Adami walls and the laminar term). L2 error / U at
    t = 0.1, 0.2 and 1 s within 0.4 %, 0.3 % and 0.1 % (measured 0.17, 0.12 and 0.05 % at H/20)."""
    sim = Simulation(load_scene(copy.deepcopy(COUETTE)), device=device)
    errors = []
    for t in (0.1, 0.2, 1.0):
        sim.advance_to(t)
        f = sim.fluid()
        y, vx = f["position"][:, 1].astype(float), f["velocity"][:, 0].astype(float)
        errors.append(float(np.sqrt(np.mean((vx - couette(y, t)) ** 2)) / U))
    print("Couette L2 error / U:", errors)
    assert errors[0] < 0.004 and errors[1] < 0.003 and errors[2] < 0.001
    lid = sim.boundary()
    top = lid["position"][:, 1] > H
    assert np.allclose(lid["velocity"][top, 0], U) and np.allclose(lid["velocity"][~top], 0.0)


def _tank_with(motion):
    return {
        "dimensions": 2,
        "particle_spacing": 0.02,
        "domain": {"min": [0.0, 0.0], "max": [1.0, 0.6]},
        "gravity": [0.0, -9.81],
        "fluid_blocks": [{"min": [0.0, 0.0], "max": [0.3, 0.2]}],
        "boundaries": [
            {"type": "tank", "min": [0.0, 0.0], "max": [1.0, 0.6], "open_top": True},
            {"type": "box", "name": "paddle", "min": [0.6, 0.1], "max": [0.66, 0.3], "motion": motion},
        ],
        "time": {"end": 0.2},
        "output": {"formats": []},
    }


def _paddle(sim):
    """The paddle's positions and velocities (n, 2), in its original particle order."""
    ids = sim.state.ids.numpy()[: sim.scheme.n_active]
    first, end = sim.model.bodies["paddle"]
    order = np.argsort(ids)
    sel = order[first:end]
    return sim.state.x.numpy()[sel, :2].astype(float), sim.state.v.numpy()[sel, :2].astype(float)


def test_sinusoid_and_rotation_are_exact(tmp_path):
    """The paddle's particles are where the motion puts them, to fp32 round-off: a sinusoid of amplitude A,
    period T and phase 30 degrees along x, x = x0 + A (sin(2 pi t / T + phi) - sin phi), v its derivative;
    a rotation at 90 deg/s about a centre, after 0.1 s every particle turned by 9 degrees, v = omega x r."""
    amp, period, phase = 0.02, 0.5, 30.0
    sim = Simulation(
        load_scene(
            _tank_with({"type": "sinusoid", "axis": [1.0, 0.0], "amplitude": amp, "period": period, "phase": phase})
        ),
        device="cpu",
    )
    x0 = _paddle(sim)[0]
    sim.advance_to(0.1)
    x, v = _paddle(sim)
    w, ph = 2 * math.pi / period, math.radians(phase)
    assert np.allclose(x[:, 0] - x0[:, 0], amp * (math.sin(w * 0.1 + ph) - math.sin(ph)), atol=1e-6)
    assert np.allclose(x[:, 1], x0[:, 1], atol=1e-7)
    assert np.allclose(v[:, 0], amp * w * math.cos(w * 0.1 + ph), atol=1e-6) and np.allclose(v[:, 1], 0.0)
    centre = np.array([0.63, 0.2])
    sim = Simulation(
        load_scene(_tank_with({"type": "rotate", "centre": centre.tolist(), "angular_velocity": 90.0})), device="cpu"
    )
    x0 = _paddle(sim)[0]
    sim.advance_to(0.1)
    x, v = _paddle(sim)
    a = math.radians(9.0)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    assert np.allclose(x, centre + (x0 - centre) @ rot.T, atol=1e-6)
    r = x - centre
    assert np.allclose(v, math.radians(90.0) * np.stack([-r[:, 1], r[:, 0]], axis=1), atol=1e-6)


def test_table_motion_interpolates(tmp_path):
    """A displacement table: linear between rows, the slope as velocity, held after the last row."""
    (tmp_path / "stroke.csv").write_text("time,dx,dy\n0.0,0.0,0.0\n0.1,0.01,0.0\n0.2,0.01,0.005\n")
    data = _tank_with({"type": "table", "file": "stroke.csv"})
    sim = Simulation(load_scene(data, base_dir=tmp_path), device="cpu")
    x0 = _paddle(sim)[0]
    sim.advance_to(0.05)
    x, v = _paddle(sim)
    assert np.allclose(x - x0, [0.005, 0.0], atol=1e-6) and np.allclose(v, [0.1, 0.0], atol=1e-5)
    sim.advance_to(0.15)
    x, v = _paddle(sim)
    assert np.allclose(x - x0, [0.01, 0.0025], atol=1e-6) and np.allclose(v, [0.0, 0.05], atol=1e-5)


def test_device_placement_is_the_host_motion(tmp_path, device):
    """``kernels.motion.place_bodies`` (the steps' placement, float64 on the device) against the host's
    ``BodyMotion.at`` (the swept bounds' sampler) for every motion type, before its start, during it and past a
    table's end: rotation, displacement, velocity, angular velocity and centre within fp32 round-off (1e-6), and
    a sinusoid's acceleration -A w^2 sin(w (t - start) + phi), zero before its start."""
    import warp as wp
    from warp_sph.kernels import motion as km

    from warp_sph.motion import BodyMotion, Motion

    (tmp_path / "stroke.csv").write_text("time,dx,dy\n0.0,0.0,0.0\n0.1,0.01,0.0\n0.2,0.01,0.005\n")
    motions = [
        {"type": "translate", "velocity": [0.3, -0.1], "start": 0.05},
        {"type": "sinusoid", "axis": [1.0, 1.0], "amplitude": 0.02, "period": 0.5, "phase": 30.0, "start": 0.05},
        {"type": "rotate", "centre": [0.63, 0.2], "angular_velocity": -90.0},
        {"type": "table", "file": "stroke.csv"},
    ]
    bodies = []
    for m in motions:
        scene = load_scene(_tank_with(m), base_dir=tmp_path)
        bodies.append(BodyMotion(scene.boundaries[1].motion, "boundaries[1].motion", scene))
    params = Motion._upload(bodies, device)
    k = len(bodies)
    out = [wp.zeros(k, dtype=wp.mat33, device=device)] + [wp.zeros(k, dtype=wp.vec3, device=device) for _ in range(6)]
    time = wp.zeros(1, dtype=wp.float64, device=device)
    for t in (0.0, 0.03, 0.05, 0.12, 0.2, 0.31):
        time.fill_(t)
        wp.launch(km.place_bodies, k, inputs=[params, time, 0], outputs=out, device=device)
        rot, disp, vel, omega, centre, acc, centre_now = (a.numpy() for a in out)
        for b, body in enumerate(bodies):
            want = body.at(t)
            for got, ref in zip((rot[b], disp[b], vel[b], omega[b], centre[b]), want, strict=True):
                np.testing.assert_allclose(got, ref, atol=1e-6, err_msg=f"{motions[b]['type']} at t = {t}")
            np.testing.assert_allclose(centre_now[b], want[4] + want[1], atol=1e-6)
        s = bodies[1].sec
        w, u = 2.0 * math.pi / s.period, np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
        a_ref = -s.amplitude * w * w * math.sin(w * (t - 0.05) + math.radians(s.phase)) * u if t >= 0.05 else 0 * u
        np.testing.assert_allclose(acc[1], a_ref, atol=1e-6)
        assert not np.any(acc[[0, 2, 3]])


BAD = [
    ({"type": "translate"}, "boundaries[1].motion.velocity", "non-zero velocity"),
    ({"type": "sinusoid", "axis": [1.0, 0.0]}, "boundaries[1].motion.axis", "amplitude > 0"),
    ({"type": "rotate"}, "boundaries[1].motion.angular_velocity", "non-zero angular velocity"),
    ({"type": "table", "file": "none.csv"}, "boundaries[1].motion.file", "no such file"),
    ({"type": "spin"}, "boundaries[1].motion.type", "must be one of translate"),
]


@pytest.mark.parametrize("motion,key_path,words", BAD, ids=[b[2] for b in BAD])
def test_bad_motion_is_refused(tmp_path, motion, key_path, words):
    with pytest.raises(SceneError) as err:
        load_scene(_tank_with(motion), base_dir=tmp_path)
    assert f"{key_path}: " in str(err.value) and words in str(err.value), str(err.value)


def test_resume_continues_the_motion(tmp_path):
    """A run resumed from a checkpoint moves its walls as the uninterrupted run does (the motion is a function
    of the simulated time, which the checkpoint carries): bit for bit after 0.05 s more."""
    from warp_sph import checkpoint

    data = _tank_with({"type": "sinusoid", "axis": [1.0, 0.0], "amplitude": 0.02, "period": 0.3})
    a = Simulation(load_scene(data, base_dir=tmp_path), device="cpu")
    a.advance_to(0.05)
    path = checkpoint.save(a, tmp_path, 1)
    b = Simulation.from_checkpoint(path, device="cpu")
    a.advance_to(0.1)
    b.advance_to(0.1)
    xa, va = _paddle(a)
    xb, vb = _paddle(b)
    assert np.array_equal(xa, xb) and np.array_equal(va, vb)
    assert np.array_equal(a.fluid()["position"], b.fluid()["position"])


def test_mixer_paddle_turns_and_the_water_resists():
    """The shipped mixer (a paddle from a mesh, rotating) at a coarse spacing (dp = 0.025 m, 3,768 fluid and 224
    paddle particles): the paddle displaces the water it overlaps (no fluid particle inside it), its particles
    turn by omega t about the axis, and past the start-up transient (t = 0.10, 0.12, 0.14 s) the water's moment on
    it about the axis opposes the rotation (measured -0.59, -0.37, -0.36 N m) while the side forces cancel by
    symmetry (below 4e-4 N measured) and the vertical one is about its buoyancy (35, 26, 24 N measured, acoustic
    noise included; rho g V = 22 N for the mesh's volume, and the coarse particles' extent adds to it)."""
    from warp_sph import geometry
    from warp_sph.probes import Probes
    from warp_sph.references import scene_file

    scene = load_scene(scene_file("mixer_3d"))
    scene.particle_spacing = 0.025
    sim = Simulation(scene, device="cpu")
    mesh = geometry.load(scene.boundaries[1], "boundaries[1]", scene.base_dir, scene.source)
    assert not np.any(geometry.inside(mesh, sim.model.x[: sim.n_fluid].astype(np.float64)))
    first, end = sim.model.bodies["paddle"]
    x0 = sim.model.x[first:end, :2].astype(float) - 0.25
    sim.advance_to(0.05)
    order = np.argsort(sim.state.ids.numpy())[first:end]
    x = sim.state.x.numpy()[order, :2].astype(float) - 0.25
    a = math.radians(180.0 * 0.05)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    assert np.allclose(x, x0 @ rot.T, atol=1e-6)
    probes = Probes(sim)
    samples = []
    for k in range(5, 8):
        sim.advance_to(0.02 * k)
        samples.append(dict(zip(probes.names, probes.sample(), strict=True)))
    moments = [s["paddle_Mz"] for s in samples]
    print("paddle moment about its axis", moments)
    assert max(moments) < 0.0
    assert all(abs(s["paddle_Fx"]) < 1.0e-3 and abs(s["paddle_Fy"]) < 1.0e-3 for s in samples)
    assert all(15.0 < s["paddle_Fz"] < 50.0 for s in samples)


@pytest.mark.parametrize("towards", ["max", "min"])
def test_damping_zone_relaxes_velocity_at_its_rate(device, towards):
    """A periodic layer sliding along x through a damping zone whose ramp runs along y: no pressure or viscous
    force acts along x (uniform lattice, no viscosity), so each particle's v_x decays as exp(-strength f t),
    f = (y - y_min) / (y_max - y_min) (towards: max) or (y_max - y) / (y_max - y_min) (towards: min): within
    1.5e-4 of v0 after 0.2 s (measured 7.2e-5)."""
    v0, rate = 0.1, 5.0
    data = {
        "dimensions": 2,
        "particle_spacing": 0.02,
        "periodic": ["x", "y"],
        "domain": {"min": [0.0, 0.0], "max": [0.4, 0.4]},
        "material": {"viscosity": 0.0},
        "solver": {"sound_speed": 10.0, "artificial_viscosity": 0.0, "density_diffusion": 0.0},
        "fluid_blocks": [{"min": [0.0, 0.0], "max": [0.4, 0.4], "velocity": [v0, 0.0]}],
        "damping": [{"min": [0.0, 0.1], "max": [0.4, 0.3], "axis": "y", "strength": rate, "towards": towards}],
        "time": {"end": 0.2},
        "output": {"formats": []},
    }
    sim = Simulation(load_scene(data), device=device)
    sim.advance_to(0.2)
    f = sim.fluid()
    y, vx = f["position"][:, 1].astype(float), f["velocity"][:, 0].astype(float)
    frac = np.clip((y - 0.1) / 0.2 if towards == "max" else (0.3 - y) / 0.2, 0.0, 1.0)
    inside = (y > 0.1) & (y < 0.3)
    expect = np.where(inside, v0 * np.exp(-rate * frac * 0.2), v0)
    err = np.abs(vx - expect).max() / v0
    print("damping: max relative error", err)
    assert err < 1.5e-4


def test_damping_zone_in_a_missing_axis_is_refused():
    data = _tank_with({"type": "translate", "velocity": [0.1, 0.0]})
    data["damping"] = [{"min": [0.5, 0.0], "max": [1.0, 0.6], "axis": "z"}]
    with pytest.raises(SceneError, match=r"damping\[0\].axis: axis 'z' does not exist in 2D"):
        load_scene(data)
    data["damping"] = [{"min": [1.0, 0.0], "max": [0.5, 0.6], "axis": "x"}]
    with pytest.raises(SceneError, match=r"damping\[0\].max: must be greater than damping\[0\].min"):
        load_scene(data)


def test_moving_walls_are_written_with_every_frame(tmp_path):
    """VTK output of a scene with a moving wall: a second series NAME_walls.pvd, frame for frame, whose points
    are the walls where they were at each frame's time."""
    import xml.etree.ElementTree as ET

    import pyvista as pv

    _run_translated_paddle(tmp_path, "walls_out", "vtk")
    files = [ds.get("file") for ds in ET.parse(tmp_path / "out" / "walls_out_walls.pvd").getroot().iter("DataSet")]
    assert len(files) == 3
    first, last = (pv.read(tmp_path / "out" / f).points for f in (files[0], files[-1]))
    shift = last[:, 0] - first[:, 0]
    assert np.isclose(shift.max(), 0.01, atol=1e-6) and np.isclose(shift.min(), 0.0, atol=1e-7)  # paddle; tank
    _renders_the_walls_where_they_are(tmp_path / "out", first)


def test_moving_walls_move_in_the_usd_stage(tmp_path):
    """USD output of a scene with a moving wall: /World/Boundary's points at each frame's time code are the walls
    where they were then (the paddle 0.1 m/s x 0.1 s = 0.01 m on at the last frame, the tank still)."""
    from pxr import Usd, UsdGeom

    _run_translated_paddle(tmp_path, "walls_usd", "usd")
    stage = Usd.Stage.Open(str(tmp_path / "out" / "walls_usd.usda"))
    points = UsdGeom.Points(stage.GetPrimAtPath("/World/Boundary")).GetPointsAttr()
    first, last = (np.asarray(points.Get(t)) for t in (0.0, 2.0))
    shift = last[:, 0] - first[:, 0]
    assert np.isclose(shift.max(), 0.01, atol=1e-6) and np.isclose(shift.min(), 0.0, atol=1e-7)
    assert np.allclose(np.asarray(points.Get(1.0))[:, 0] - first[:, 0], shift / 2, atol=1e-6)
    (tmp_path / "out" / "walls_usd.pvd").unlink(missing_ok=True)
    _renders_the_walls_where_they_are(tmp_path / "out", first)


def _run_translated_paddle(tmp_path, name, fmt):
    """The tank with a paddle moving at 0.1 m/s for 0.1 s (3 frames) written as ``fmt`` to ``tmp_path/out``."""
    from tests.test_cli_api import _write
    from warp_sph.cli import main

    data = _tank_with({"type": "translate", "velocity": [0.1, 0.0]})
    data["name"] = name
    data["output"] = {"fps": 20, "formats": [fmt]}
    data["time"] = {"end": 0.1}
    scene = _write(tmp_path, data)
    assert main([str(scene), "--device", "cpu", "--quiet", "--out", str(tmp_path / "out")]) == 0


def _renders_the_walls_where_they_are(out, first):
    """The renderer reads one boundary per frame, the last 0.01 m on for the paddle."""
    import pyvista as pv

    from warp_sph.render import load_mesh, read_series

    _name, frames, boundary, _info = read_series(out)
    assert isinstance(boundary, list) and len(boundary) == len(frames) == 3
    last = np.asarray(load_mesh(pv, boundary[-1]).points)
    assert np.isclose((last[:, 0] - first[:, 0]).max(), 0.01, atol=1e-6)


def test_adami_walls_balance_the_moving_wall_s_own_acceleration():
    """Adami walls in a tank with a paddle oscillating along x (sinusoid, at its largest acceleration
    A w^2) and a plate turning about a centre (centripetal omega^2 r): the wall pressure from the pass equals
    the brute-force p_w = max(0, (sum_f p_f W + (g - a_w) . sum_f rho_f (x_w - x_f) W) / sum_f W) with
    a_w = a + omega x (omega x r), to fp32 round-off (measured 0.03 Pa). The acceleration term changes p_w by
    up to 130 Pa here, so leaving it out fails by far."""
    from warp_sph.kernels.constants import GAMMA

    from warp_sph.smoothing import kernel_params, kernel_values

    amplitude, period = 0.02, 0.25  # A w^2 = 12.6 m/s^2
    scene = load_scene(
        {
            "dimensions": 2,
            "particle_spacing": 0.01,
            "gravity": [0.0, -9.81],
            "domain": {"min": [0.0, 0.0], "max": [0.4, 0.4]},
            "solver": {"boundary_model": "adami", "viscosity_model": "laminar", "expected_max_speed": 1.5},
            "fluid_blocks": [  # water 0.2 m deep around the paddle and the plate
                {"min": [0.0, 0.0], "max": [0.1, 0.2]},
                {"min": [0.13, 0.0], "max": [0.25, 0.2]},
                {"min": [0.25, 0.0], "max": [0.4, 0.08]},
                {"min": [0.25, 0.11], "max": [0.4, 0.2]},
                {"min": [0.35, 0.08], "max": [0.4, 0.11]},
            ],
            "boundaries": [
                {"type": "tank", "min": [0.0, 0.0], "max": [0.4, 0.4], "open_top": True},
                {
                    "type": "box",
                    "name": "paddle",
                    "min": [0.1, 0.05],
                    "max": [0.13, 0.25],
                    "motion": {"type": "sinusoid", "axis": [1.0, 0.0], "amplitude": amplitude, "period": period},
                },
                {
                    "type": "box",
                    "name": "plate",
                    "min": [0.25, 0.08],
                    "max": [0.35, 0.11],
                    "motion": {"type": "rotate", "centre": [0.3, 0.3], "angular_velocity": 360.0},
                },
            ],
            "time": {"end": 1.0},
            "output": {"formats": []},
        }
    )
    sim = Simulation(scene, device="cpu")
    t = period / 4  # sin(w t) = 1: the paddle's acceleration is -A w^2 along x
    sim.motion.apply(sim.state, t, sim.scheme.n_active)
    s = sim.scheme
    s.sort(sim.state)
    rec = s.sorted.rec
    s.complete(rec)
    a = rec.x_rho.numpy().astype(np.float64)
    ids = s.sorted.ids.numpy()
    x, rho = a[:, :2], np.abs(a[:, 3])
    fluid = ids < sim.n_fluid
    m = sim.model
    bodies = {name: range(*m.bodies[name]) for name in ("paddle", "plate")}
    w_ = 2 * np.pi / period
    omega = np.radians(360.0)
    acc = np.zeros((len(ids), 2))
    acc[np.isin(ids, bodies["paddle"])] = [-amplitude * w_**2, 0.0]
    plate = np.isin(ids, bodies["plate"])
    acc[plate] = -(omega**2) * (x[plate] - [0.3, 0.3])
    g = np.array([0.0, -9.81])
    params = kernel_params(scene.solver.kernel, 2, m.h)
    p_f = m.b_tait * ((rho[fluid] / m.rho0) ** GAMMA - 1.0)
    worst, effect, hydro = 0.0, 0.0, 0.0
    for w in np.flatnonzero(~fluid):
        r = np.linalg.norm(x[w] - x[fluid], axis=1)
        near = r < m.support
        if not near.any():
            continue
        kw = kernel_values(params, r[near], "cpu").astype(np.float64)
        sum_rho_r = ((rho[fluid][near] * kw)[:, None] * (x[w] - x[fluid][near])).sum(axis=0)
        expected = max(0.0, (p_f[near] @ kw + (g - acc[w]) @ sum_rho_r) / kw.sum())
        got = m.b_tait * ((rho[w] / m.rho0) ** GAMMA - 1.0)
        worst = max(worst, abs(got - expected))
        effect = max(effect, abs(acc[w] @ sum_rho_r / kw.sum()))
        hydro = max(hydro, abs(g @ sum_rho_r / kw.sum()))
    assert effect > 0.5 * hydro  # the walls' accelerations weigh like gravity here (130 against 198 Pa)
    assert worst < 0.06, (worst, effect)  # [Pa]; fp32 densities near rho0 resolve about 0.01 Pa
