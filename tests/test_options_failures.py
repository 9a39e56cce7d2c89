"""Solver options beyond the defaults, and runs that become unphysical stopping with a clear message."""

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from tests.conftest import run_cli
from tests.test_cli_api import TINY, _set
from warp_sph.scene import load_scene
from warp_sph.simulation import Simulation, SimulationError


@pytest.mark.parametrize(
    "option",
    [
        {"density_model": "summation"},
        {"integrator": "verlet"},
        {"viscosity_model": "laminar"},
        {"density_diffusion_model": "molteni"},
        {"kernel": "cubic_spline", "smoothing_ratio": "auto"},
        {"kernel": "quintic_spline", "smoothing_ratio": "auto"},
        {"kernel": "lucy", "smoothing_ratio": "auto"},
        {"shifting": 1.0},
        {"boundary_model": "adami"},
    ],
    ids=lambda o: "-".join(str(v) for v in o.values()),
)
def test_options_run_a_column_collapse(option, device, tmp_path):
    """Every option keeps a 5 x 10 dp column collapsing stably for 0.05 s: finite, falling, and its
    densities within 3 % of rho0 (Mach 0.1 by construction of c0 gives density changes of about 1 %)."""
    data = _set(TINY, "solver", dict(TINY["solver"], **option))
    sim = Simulation(load_scene(data, base_dir=tmp_path), device=device)
    y0 = sim.fluid()["position"][:, 1].mean()
    sim.advance_to(0.05)
    f = sim.fluid()
    assert np.all(np.isfinite(f["position"])) and np.all(np.isfinite(f["density"]))
    assert f["position"][:, 1].mean() < y0
    assert np.all(np.abs(f["density"] / 1000.0 - 1.0) < 0.03)


def test_laminar_viscosity_decays_a_shear_wave(device):
    """A shear wave u_x = U sin(k y) in a doubly periodic unit box (no gravity, laminar viscosity
    nu = 0.05 m^2/s, Re = 20) decays as exp(-nu k^2 t) (the diffusion equation's mode). Its amplitude,
    projected on sin(k y), over t <= 0.2 s at L/20 and h = 2 dp: decay rate measured 3.1 % below nu k^2 (the
    SPH Laplacian's lattice error: 1.1 % at L/40); bound 6 % (a viscosity 10 times too small is -90 %)."""
    nu, k = 0.05, 2.0 * np.pi
    scene = load_scene(
        {
            "dimensions": 2,
            "particle_spacing": 0.05,
            "periodic": ["x", "y"],
            "domain": {"min": [0.0, 0.0], "max": [1.0, 1.0]},
            "material": {"viscosity": nu},
            "solver": {"sound_speed": 10.0, "viscosity_model": "laminar", "smoothing_ratio": 2.0},
            "fluid_blocks": [{"min": [0.0, 0.0], "max": [1.0, 1.0]}],
            "time": {"end": 0.2},
        }
    )
    sim = Simulation(scene, device=device)
    v = np.zeros((sim.model.n, 3), np.float32)
    v[:, 0] = np.sin(k * sim.model.x[:, 1])
    sim.state.upload(sim.model.x, v, sim.model.rho)
    sim.scheme.prepare(sim.state)
    sim.dt = sim.scheme.stable_dt()
    ts, amps = [], []
    for t in np.linspace(0.0, 0.2, 11):
        sim.advance_to(t)
        f = sim.fluid()
        s = np.sin(k * f["position"][:, 1])
        amps.append(np.sum(f["velocity"][:, 0] * s) / np.sum(s * s))
        ts.append(sim.time)
    rate = -np.polyfit(ts, np.log(amps), 1)[0]
    print(f"decay rate {rate:.4f} 1/s against nu k^2 = {nu * k * k:.4f}: {rate / (nu * k * k) - 1:+.4f}")
    assert rate == pytest.approx(nu * k * k, rel=0.06)


def test_fluid_leaving_the_domain_stops_with_where_and_when(tmp_path):
    data = _set(TINY, "fluid_blocks.0.velocity", [0.0, 3.0])  # thrown upward out of the open tank
    data = _set(data, "time.end", 0.2)
    sim = Simulation(load_scene(data, base_dir=tmp_path), device="cpu")
    with pytest.raises(SimulationError) as info:
        sim.run()
    msg = str(info.value)
    assert "left the domain" in msg and "t = " in msg and "step" in msg and "first ids" in msg
    assert "likely cause" in msg


def test_blow_up_stops_the_cli_and_keeps_earlier_frames(tmp_path):
    """A sound speed 100 times too low (Mach >> 1) with an absurd CFL number blows the run up; the command
    exits 1 with the message, and the frames written before stay a valid series."""
    data = _set(TINY, "solver", dict(TINY["solver"], sound_speed=0.05, cfl=1.0))
    data = _set(data, "time.end", 1.0)
    data = _set(data, "output.formats", ["vtk"])
    scene = tmp_path / "blow.yaml"
    scene.write_text(yaml.safe_dump(data))
    r = run_cli(scene, "--device", "cpu")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "error: " in r.stderr and "t = " in r.stderr and "Traceback" not in r.stderr
    out = tmp_path / "out" / "tiny_cli"
    sets = ET.parse(out / "tiny_cli.pvd").getroot().findall("./Collection/DataSet")
    assert len(sets) >= 1
    pv = pytest.importorskip("pyvista")
    for ds in sets:
        assert pv.read(out / ds.get("file")).n_points > 0
    assert not list(out.glob("*.tmp"))


def test_collapsing_time_step_stops_the_run(tmp_path):
    data = _set(TINY, "time.dt_min", 0.5)  # any real step is smaller: the floor trips at once
    sim = Simulation(load_scene(data, base_dir=tmp_path), device="cpu")
    with pytest.raises(SimulationError, match=r"time step collapsed at t = 0 s, step 0: dt = .* below time.dt_min"):
        sim.step()


@pytest.mark.parametrize("integrator", ["symplectic", "verlet"])
def test_zero_step_changes_nothing(integrator, device, tmp_path):
    """A step of dt = 0 must return the same particles (reordered by cell): sorting, packing and the
    integrator's update must be exact identities at dt = 0."""
    data = _set(TINY, "solver", dict(TINY["solver"], integrator=integrator))
    sim = Simulation(load_scene(data, base_dir=tmp_path), device=device)
    sim.advance_to(0.01)
    before = {**{"f_" + k: v for k, v in sim.fluid().items()}, **{"b_" + k: v for k, v in sim.boundary().items()}}
    scheme = sim.scheme
    scheme.steps_taken = 0  # Verlet: a first-order step, so dt = 0 keeps the velocity (not v^{n-1})
    scheme.step(sim.state, sim.state, 0.0)
    after = {**{"f_" + k: v for k, v in sim.fluid().items()}, **{"b_" + k: v for k, v in sim.boundary().items()}}
    for k in ("f_position", "f_velocity", "b_position", "b_velocity", "b_density"):
        np.testing.assert_array_equal(before[k], after[k], err_msg=k)


def test_symplectic_half_step_reuses_the_cell_list(device, tmp_path):
    """The symplectic half-step evaluation runs on the cell list built at t, searched farther by the
    half-step's largest displacement. At dt = 0 the half-step state equals the step's start, so its rates
    must equal a fresh evaluation of the start (particle kinds and neighbours included)."""
    sim = Simulation(load_scene(TINY, base_dir=tmp_path), device=device)
    sim.advance_to(0.01)
    scheme = sim.scheme
    scheme.step(sim.state, sim.state, 0.0)
    half = (scheme.dvdt.numpy().copy(), scheme.drhodt.numpy().copy())  # the half-step pass ran last
    scheme.sort(sim.state)
    scheme.rates(scheme.sorted.rec)
    np.testing.assert_array_equal(half[0], scheme.dvdt.numpy())
    np.testing.assert_array_equal(half[1], scheme.drhodt.numpy())
    assert np.abs(half[0]).max() > 0.0


def test_background_pressure_moves_nothing_at_rest(device, tmp_path):
    """A uniform background pressure adds only sum_j m 2 p_b / rho^2 grad W, which vanishes on a periodic
    lattice at rest: the fluid stays at rest, and reported pressures exclude p_b."""
    scene = load_scene(
        {
            "dimensions": 2,
            "particle_spacing": 0.05,
            "periodic": ["x", "y"],
            "domain": {"min": [0.0, 0.0], "max": [1.0, 1.0]},
            "solver": {"sound_speed": 10.0, "background_pressure": 1.0e5},
            "fluid_blocks": [{"min": [0.0, 0.0], "max": [1.0, 1.0]}],
            "time": {"end": 0.05},
        }
    )
    sim = Simulation(scene, device=device)
    x0 = sim.fluid()["position"]
    sim.advance_to(0.05)
    f = sim.fluid()
    assert np.abs(f["velocity"]).max() < 1e-4
    assert np.abs(f["position"] - x0).max() < 1e-6
    assert np.abs(f["pressure"]).max() < 1.0


def test_shifting_keeps_a_free_surface_in_place(device):
    """Particle shifting moves particles down the concentration gradient, which at a free surface points out
    of the fluid: only its tangential part may act there, or the fluid would expand. A still tank, depth
    H = 0.3 m at dp = H/15, with shifting 1.0 for 0.5 s: the surface stays within dp/2 of H (measured about
    -0.2 dp, as without shifting) and the mean height of the particles within 1 % of H/2."""
    h, dp = 0.3, 0.02
    scene = load_scene(
        {
            "dimensions": 2,
            "particle_spacing": dp,
            "domain": {"min": [0.0, 0.0], "max": [0.3, 0.6]},
            "gravity": [0.0, -9.81],
            "solver": {"shifting": 1.0},
            "fluid_blocks": [{"min": [0.0, 0.0], "max": [0.3, h]}],
            "boundaries": [{"type": "tank", "min": [0.0, 0.0], "max": [0.3, 0.6], "open_top": True}],
            "time": {"end": 0.5},
        }
    )
    sim = Simulation(scene, device=device)
    sim.advance_to(0.5)
    y = sim.fluid()["position"][:, 1]
    top = np.sort(y)[-15:].mean()  # the top row (15 particles across)
    print(f"top row {(top - (h - dp / 2)) / dp:+.3f} dp from its start, mean height {y.mean() / (h / 2):.4f} H/2")
    assert abs(top - (h - dp / 2)) < 0.5 * dp
    assert y.mean() == pytest.approx(h / 2, rel=0.01)


def _thrown(fraction):
    """TINY plus one particle thrown up through the open top of the tank (50 + 1 fluid particles)."""
    data = _set(
        TINY, "fluid_blocks", TINY["fluid_blocks"] + [{"min": [0.1, 0.17], "max": [0.11, 0.18], "velocity": [0.0, 3.0]}]
    )
    data = _set(data, "stop", {"escaped_fraction": fraction})
    return _set(data, "output.formats", ["vtk"])


def test_an_escaped_particle_is_removed_and_the_run_goes_on(tmp_path):
    """One particle of 51 leaves the domain: it is removed (counted in the progress line, the summary and
    run.json, its last state in escaped.csv), the others run to the end, exit 0."""
    scene = tmp_path / "thrown.yaml"
    scene.write_text(yaml.safe_dump(_thrown(0.05)))
    r = run_cli(scene, "--device", "cpu")
    assert r.returncode == 0, r.stderr
    assert "1 fluid particle(s) left the domain and were removed" in r.stderr and "(1 escaped: escaped.csv)" in r.stdout
    out = tmp_path / "out" / "tiny_cli"
    info = json.loads((out / "run.json").read_text())
    assert info["escaped"] == 1 and info["simulated_time"] == pytest.approx(0.04)
    rows = np.loadtxt(out / "escaped.csv", delimiter=",", skiprows=1, ndmin=2)
    assert rows.shape == (1, 7) and rows[0, 1] == 50 and rows[0, 3] > 0.2  # id 50, above the domain's top
    last = sorted(out.glob("tiny_cli_0*.vtp"))[-1]
    pv = pytest.importorskip("pyvista")
    assert pv.read(last).n_points == 50


def test_too_many_escaped_particles_stop_the_run(tmp_path):
    """Above stop.escaped_fraction the run stops (exit 1) with the message, frames written so far intact."""
    scene = tmp_path / "thrown.yaml"
    scene.write_text(yaml.safe_dump(_thrown(0.01)))
    r = run_cli(scene, "--device", "cpu")
    assert r.returncode == 1 and "more than stop.escaped_fraction = 0.01" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert ET.parse(tmp_path / "out" / "tiny_cli" / "tiny_cli.pvd").getroot().findall("./Collection/DataSet")


def test_a_sound_speed_too_low_warns_once(tmp_path):
    """A sound speed far too low for the flow (c0 = 2 m/s for a surge of about 1 m/s) compresses the fluid by far
    more than 3 %: the run warns once, naming the key to change; the run.json records the largest Mach number
    seen."""
    data = _set(TINY, "solver", dict(TINY["solver"], sound_speed=2.0))
    scene = tmp_path / "slow_sound.yaml"
    scene.write_text(yaml.safe_dump(_set(data, "output.formats", [])))
    r = run_cli(scene, "--device", "cpu", "--end-time", "0.1")
    assert r.stderr.count("warning: at t = ") == 1 and "solver.expected_max_speed" in r.stderr, r.stderr
    assert "of the fluid is compressed by more than 3 %" in r.stderr
    info = json.loads((tmp_path / "out" / "tiny_cli" / "run.json").read_text())
    assert info["max_mach"] > 0.1
