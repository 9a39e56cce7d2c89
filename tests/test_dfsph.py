"""Divergence-free SPH (``solver.scheme: dfsph``): its scene keys, its linear system, the still tank and the dam
break against weakly-compressible SPH and an incompressible reference (Koshizuka & Oka 1996).

Each tolerance is stated beside its assertion with the value measured at that resolution.
"""

import math

import numpy as np
import pytest
import yaml
from warp_sph.kernels import dfsph_solver as kds

from tests.test_cli_api import TINY, _set
from warp_sph import validate
from warp_sph.references import load_csv, scene_file
from warp_sph.scene import SceneError, load_scene
from warp_sph.schemes.dfsph import SHIFT_STRAIN
from warp_sph.simulation import Simulation, SimulationError

A = 0.05715  # Martin & Moyce's column width [m]
G = 9.81


def test_scheme_keys_belong_to_their_scheme(tmp_path):
    """A WCSPH-only key in a DFSPH scene, and a DFSPH-only key in a WCSPH scene, are errors naming the key."""
    dfsph = _set(TINY, "solver", dict(TINY["solver"], scheme="dfsph", sound_speed=20.0))
    with pytest.raises(SceneError, match=r"solver\.sound_speed: applies to solver\.scheme wcsph only.*dfsph reads"):
        load_scene(dfsph, base_dir=tmp_path)
    wcsph = _set(TINY, "solver", dict(TINY["solver"], density_tolerance=0.001))
    with pytest.raises(SceneError, match=r"solver\.density_tolerance: applies to solver\.scheme dfsph only"):
        load_scene(wcsph, base_dir=tmp_path)
    ok = load_scene(_set(TINY, "solver", dict(TINY["solver"], scheme="dfsph", density_tolerance=0.001)), tmp_path)
    assert ok.solver.scheme == "dfsph" and ok.solver.density_tolerance == 0.001


def _tank(dp, ratio=2.0, **solver):
    data = yaml.safe_load(scene_file("hydrostatic_2d").read_text())
    data["solver"] = {"scheme": "dfsph", "kernel": "wendland_c2", "smoothing_ratio": ratio, **solver}
    data["particle_spacing"] = dp
    data["output"]["formats"] = []
    data["probes"] = []
    return load_scene(data)


def test_solver_system_is_symmetric_and_its_radius_estimated(device):
    """The velocity correction is minus the transpose of the density-change operator, so A = D (D^-1 A) is
    symmetric (D = rho / alpha, the Jacobi diagonal, at dt = 1), walls' pressure unknowns included; the power
    iteration that sets the Jacobi relaxation finds its largest eigenvalue. Assembled column by column on an
    8 x 8 tank (dp = 0.05 m, h = 2 dp): asymmetry measured 2e-7 of |A|, bound 1e-4; the 40-step estimate
    1.1 % below numpy's eigenvalue (a power iteration approaches it from below; the relaxation keeps half the
    stability limit, so this costs nothing), bound 2 %."""
    sim = Simulation(_tank(0.05), device=device)
    s = sim.scheme
    n = s.n_active
    alpha = s.alpha.numpy()[:n]
    unknowns = np.flatnonzero(alpha > 0.0)
    rho = s.rho.numpy()[:n]
    columns = []
    s._in.solver, s._in.density_weight, s._in.done, s._in.omega = 0, 0.0, s._never, 1.0
    s.dt_step.fill_(1.0)
    s._in.chebyshev = 0  # one plain sweep: k = D^-1 e
    s._in.divergence_floor = 0.0  # every unknown's row (the divergence solver leaves out particles short of neighbours)
    s._in.vel, s._out.vel, s._in.kappa, s._in.accumulate = s.vel, s.vel, s.kappa, 0
    s._out.kappa_sum = s.kappa_sum[0]
    for j in unknowns:
        k = np.zeros(s.n, np.float32)
        k[j] = 1.0
        s.kappa.assign(k)
        s.vel.zero_()
        s._launch(kds.CORRECT)
        s.kappa_sum.assign(np.full((2, s.n), 1.0e30, np.float32))  # no projection
        s._launch(kds.ERROR)
        columns.append(-s.kappa.numpy()[unknowns])  # (D^-1 A) e_j
    m = np.array(columns, dtype=np.float64).T
    a = (rho[unknowns] / alpha[unknowns])[:, None] * m
    asymmetry = np.abs(a - a.T).max() / np.abs(a).max()
    print(f"unknowns {len(unknowns)} asymmetry {asymmetry:.2e} lambda_max {s.lambda_max:.4f}")
    assert asymmetry < 1.0e-4
    exact = float(np.max(np.linalg.eigvals(m).real))
    assert abs(s.lambda_max - exact) < 0.02 * exact, (s.lambda_max, exact)
    s.kappa.zero_()
    s.kappa_sum.zero_()


def _run_validate(case, resolution, device, tmp_path):
    validate.SCHEME = "dfsph"
    try:
        return validate.CASES[case][0](resolution, device, tmp_path)
    finally:
        validate.SCHEME = None


def test_still_tank_ci(device, tmp_path):
    """``validate hydrostatic_2d --scheme dfsph`` at H/20 (dp = 0.02 m, h = 2 dp, XSPH 0.01, the case's damping
    under DFSPH: ``validate.SCHEME_KEYS``; 471 steps to 2 s, 10 density iterations per step with Chebyshev's
    sweeps, 25 with the relaxed Jacobi sweep alone). p = rho0 g (H - y) at y = H/4, H/2, 3H/4 (mean of 101
    samples over 1.5-2 s, relative to rho0 g H): measured at most 1.3 % (0.5-1.3 % at density tolerances 4.9e-4
    to 5.1e-4; the target is 2 %), bound 2.5 %. Max speed at 2 s: measured 0.013-0.022 sqrt(g H), bound
    0.045. Kinetic energy per unit volume at 2 s: measured 1.2-1.6e-5 rho0 g H (the 1e-5 target holds at the
    case's H/40: 7e-6), bound 3.5e-5; undamped it reads 1.2e-4, the noise each step's solve leaves
    (docs/validation.md). No particle in a wall; every step's solve converged."""
    sim, _rows, metrics, _plots = _run_validate("hydrostatic_2d", 20, device, tmp_path)
    print([(m[0], round(m[1], 6)) for m in metrics], sim.scheme.stats())
    value = {name: v for name, v, _target in metrics}
    probes = [v for name, v in value.items() if name.startswith("pressure at (")]
    assert len(probes) == 3 and max(probes) < 0.025
    assert value["max speed at 2 s / sqrt(g H)"] < 0.045
    assert value["kinetic energy per unit volume at 2 s / (rho0 g H)"] < 3.5e-5
    assert value["fluid particles inside a wall at 2 s (the tank's faces, inside a box)"] == 0
    stats = sim.scheme.stats()
    assert stats["density_error"] <= sim.scene.solver.density_tolerance
    assert stats["mean_iterations"] < 18  # measured 10; Jacobi's sweeps alone 25, the unrelaxed sweep the cap (100)


@pytest.mark.slow
def test_still_tank_at_the_case_resolution(device, tmp_path):
    """DFSPH's still tank: ``validate hydrostatic_2d --scheme dfsph`` at H/40 (the case's resolution,
    h = 2 dp, XSPH 0.01, ``validate.SCHEME_KEYS``). p = rho0 g (H - y) at y = H/4, H/2, 3H/4 (mean of 101 samples
    over 1.5-2 s): measured 1.92, 0.97, 0.25 % of rho0 g H (the deepest 1.70-1.92 % at density tolerances 4.9e-4
    to 5.1e-4); kinetic energy per unit volume at 2 s 7.0e-6 rho0 g H (6.1-7.0e-6); bounds the targets,
    2 % and 1e-5 (WCSPH's). No particle in a wall, the mean density error below the tolerance."""
    sim, _rows, metrics, _plots = _run_validate("hydrostatic_2d", 40, device, tmp_path)
    value = {name: v for name, v, _target in metrics}
    print(value)
    probes = [v for name, v in value.items() if name.startswith("pressure at (")]
    assert len(probes) == 3 and max(probes) < 0.02
    assert value["kinetic energy per unit volume at 2 s / (rho0 g H)"] < 1.0e-5
    assert value["fluid particles inside a wall at 2 s (the tank's faces, inside a box)"] == 0
    assert sim.scheme.stats()["mean_density_error"] <= sim.scene.solver.density_tolerance


@pytest.mark.slow
def test_taylor_green_decay_rate_at_l50(device, tmp_path, monkeypatch):
    """DFSPH's Taylor-Green: ``validate taylor_green_2d --scheme dfsph`` (Re = 100, L/50, h = 2 dp,
    shifting 1), the decay rate over t <= 1 s against -8 pi^2 / Re. max|u| is one particle's speed, which carries
    the particles' velocity noise (4-6 % of the mode's amplitude), so one run is one draw: over nine density and
    divergence tolerances around the defaults its rate was 0.3-4.2 % off (median 2.4 %). The assertion takes the
    median of three draws, density tolerances 4.9e-4, 5e-4 and 5.1e-4: measured 2.4, 3.0, 0.3 % (median 2.4 %;
    with SHIFT_STRAIN 0.015 8.4, 4.0, 6.1 %), bound the 3 % target. The kinetic energy's rate, measured 0.05-0.16 %,
    bound 0.4 % in each."""
    rates = []
    for tolerance in (4.9e-4, 5.0e-4, 5.1e-4):
        monkeypatch.setitem(validate.SCHEME_KEYS, ("taylor_green_2d", "dfsph"), {"density_tolerance": tolerance})
        _sim, _rows, metrics, _plots = _run_validate("taylor_green_2d", 50, device, tmp_path)
        value = {name.split(":")[0]: v for name, v, _target in metrics}
        rates.append(value["decay rate of max|u| over t <= 1 s"])
        assert value["decay rate of kinetic energy (2b)"] < 0.004, (tolerance, value)
    print("max|u| decay rate errors", rates)
    assert float(np.median(rates)) < 0.03, rates


def _fronts(scheme, resolution, times, device):
    data = yaml.safe_load(scene_file("dam_break_2d").read_text())
    if scheme == "dfsph":
        data["solver"] = {"scheme": "dfsph", "kernel": "wendland_c2", "smoothing_ratio": 1.3}
    data["particle_spacing"] = A / resolution
    data["output"]["formats"] = []
    sim = Simulation(load_scene(data), device=device)
    out = []
    for t in times:
        sim.advance_to(t)
        out.append(sim.fluid()["position"][:, 0].max() / A)
    return np.array(out), sim


T_FRONT = np.array([0.93, 1.85, 2.78])  # T = t sqrt(2 g / a)


def test_dam_break_front_matches_wcsph_ci(device):
    """Dam break at a/20, h = 1.3 dp: the surge front Z = z / a of DFSPH against WCSPH at the same spacing, at
    T = 0.93, 1.85, 2.78. Measured -0.15 %, -0.08 %, -0.7 % (before Chebyshev's sweeps -0.8 %, -1.5 %, +0.8 %);
    bound 3 %. DFSPH takes 15x fewer steps (283 against 4,385 to T = 2.78)."""
    times = T_FRONT / math.sqrt(2 * G / A)
    z_df, sim_df = _fronts("dfsph", 20, times, device)
    z_wc, sim_wc = _fronts("wcsph", 20, times, device)
    print("dfsph", z_df, sim_df.steps, "wcsph", z_wc, sim_wc.steps)
    assert np.max(np.abs(z_df / z_wc - 1.0)) < 0.03
    assert sim_df.steps * 5 < sim_wc.steps


@pytest.mark.slow
def test_dam_break_front_against_koshizuka_oka(device):
    """Dam break at a/40 (the shipped spacing), h = 1.3 dp: the DFSPH front against Koshizuka & Oka's (1996) MPS
    computation (an incompressible solver's converged front; ``warp_sph/data``), and against WCSPH at the same
    spacing, at T = 0.93, 1.85, 2.78. Measured against K&O -2.1 %, -2.2 %, -2.0 %, against WCSPH +0.05 %, -0.4 %,
    -0.4 % (with Chebyshev's sweeps; before them -1.6, -2.2, -1.2 and +0.6, -0.4, +0.3 %; before the contact pass
    and the diagonal's floor -1.9, -2.6, -1.8 and +0.2, -0.8, -0.2 %); bound 3 % each (the targets)."""
    times = T_FRONT / math.sqrt(2 * G / A)
    ko = load_csv("koshizuka_oka_1996_mps_front.csv")
    ref = np.interp(T_FRONT, ko[:, 0], ko[:, 1])
    z_df, _ = _fronts("dfsph", 40, times, device)
    z_wc, _ = _fronts("wcsph", 40, times, device)
    print("dfsph", z_df, "wcsph", z_wc, "K&O", ref)
    assert np.max(np.abs(z_df / ref - 1.0)) < 0.03
    assert np.max(np.abs(z_df / z_wc - 1.0)) < 0.03


def test_first_step_starts_from_the_hydrostatic_pressure(device):
    """The first step's density solve starts from the still water's pressure (``Model.p_hydrostatic``, p = rho0 g
    depth, as stiffness p / rho0^2, WARM_START's half of it like any step's warm start) instead of none. The dam
    break at a/40 (h = 1.3 dp, a column 40 particles deep) took its first three steps at the 100-iteration cap
    from no pressure (measured 100, 100, 100, 2); from the hydrostatic pressure 100, 27, 2, 2. Bound on the first
    four steps' sum: 200 (measured 131; 302 without). The start is the pressure by id: fluid at its depth below its
    block's top, walls under water at theirs, dry walls none."""
    data = yaml.safe_load(scene_file("dam_break_2d").read_text())
    data["solver"] = {"scheme": "dfsph", "kernel": "wendland_c2", "smoothing_ratio": 1.3}
    data["particle_spacing"] = A / 40
    data["output"]["formats"] = []
    sim = Simulation(load_scene(data), device=device)
    m = sim.model
    depth = m.p_hydrostatic / (m.rho0 * np.linalg.norm(m.gravity))
    fluid_top = m.x[: m.n_fluid, 1].max() + 0.5 * m.dp  # the block's top
    assert np.allclose(depth[: m.n_fluid], fluid_top - m.x[: m.n_fluid, 1], atol=1e-5)
    assert depth[m.n_fluid :].max() > 0.0 and depth[m.n_fluid :].min() == 0.0
    iterations = []
    for _ in range(4):
        sim.step()
        iterations.append(sim.scheme.last["iterations"])
    print(iterations)
    assert sum(iterations) < 200


def test_run_summary_and_blow_up_speak_of_dfsph_not_a_sound_speed():
    """DFSPH has no sound speed: run.json's summary carries no sound_speed or max_mach (WCSPH's does) but the
    solver's iterations, and a blow-up names DFSPH's knobs (cfl, dt_max, max_iterations), not c0."""
    sim = Simulation(_tank(0.05), device="cpu")
    info = sim.summary()
    assert "sound_speed" not in info and "max_mach" not in info and "mean_iterations" in info
    wcsph = load_scene(_set(TINY, "solver", dict(TINY["solver"], scheme="wcsph")))
    assert {"sound_speed", "max_mach"} <= set(Simulation(wcsph, device="cpu").summary())
    x = sim.state.x.numpy()
    x[0] = np.nan
    sim.state.x.assign(x)
    with pytest.raises(SimulationError, match=r"blew up .*lower solver\.cfl or solver\.dt_max") as err:
        sim.check()
    assert "sound speed" not in str(err.value)


def test_time_step_follows_the_fastest_particle():
    """dt = min(cfl dp / max|v|, dt_max) (no sound speed): dt_max at rest; 0.2 x 0.05 m / 1 m/s = 0.01 s for water
    started at 1 m/s, and the same rule from the fastest particle after a few steps."""
    assert Simulation(_tank(0.05, dt_max=0.004), device="cpu").dt == pytest.approx(0.004)
    scene = _tank(0.05, dt_max=0.05)
    scene.fluid_blocks[0].velocity = [1.0, 0.0]
    sim = Simulation(scene, device="cpu")
    assert sim.dt == pytest.approx(0.01, rel=1e-5)
    for _ in range(3):
        sim.step()
    v = np.linalg.norm(sim.fluid()["velocity"], axis=1).max()
    assert sim.dt == pytest.approx(min(0.2 * 0.05 / v, 0.05), rel=1e-5)
    assert not sim.scheme.weakly_compressible


def _taylor_green(resolution):
    data = yaml.safe_load(scene_file("taylor_green_2d").read_text())
    data["solver"] = {"scheme": "dfsph", "kernel": "wendland_c2", "smoothing_ratio": 2.0, "shifting": 1.0}
    data["particle_spacing"] = 1.0 / resolution
    data["output"]["formats"], data["probes"] = [], []
    return load_scene(data)


def test_enclosed_flow_keeps_pressure_below_the_mean(device):
    """Every axis periodic: the solvers take pressure relative to the mean (no projection to k >= 0, the error
    from the mean density), so the low pressure at a Taylor-Green vortex's centres holds it together. Re = 100,
    L/20, h = 2 dp, shifting 1: the kinetic energy against KE(0) exp(-16 pi^2 t / Re) at t = 0.1 s, measured
    +1.2 to +1.3 % at density tolerances 4.9e-4 to 5.1e-4 (+4.5 to +6.3 % with the shorter steps of SHIFT_STRAIN
    0.015), bound 3 % (projected as in a free-surface flow, the vortex breaks up: -61 %)."""
    sim = Simulation(_taylor_green(20), device=device)
    assert sim.scheme.enclosed
    ke0 = float(np.sum(sim.fluid()["velocity"] ** 2))
    sim.advance_to(0.1)
    ke = float(np.sum(sim.fluid()["velocity"] ** 2))
    expected = ke0 * math.exp(-16.0 * math.pi**2 * sim.time / 100.0)
    assert abs(ke / expected - 1.0) < 0.03, ke / expected


def test_shifting_bounds_the_strain_per_step(device):
    """With particle shifting, dt <= SHIFT_STRAIN / max |S| (S = (grad v + grad v^T) / 2), measured before the
    first step: Taylor-Green's largest strain rate is sqrt(2) U k (U = 1 m/s, k = 2 pi / L), so the first dt is
    SHIFT_STRAIN / (sqrt(2) 2 pi) = 2.25 ms, not the velocity CFL's 4 ms. At L/50 the SPH gradient reads the
    strain 2.5 % low (dt +2.5 %); bound 5 %."""
    sim = Simulation(_taylor_green(50), device=device)
    expected = SHIFT_STRAIN / (math.sqrt(2.0) * 2.0 * math.pi)
    assert sim.dt == pytest.approx(expected, rel=0.05)


def test_droplet_stops_at_the_wall(device):
    """A droplet of 2 x 2 particles falling at 3 m/s onto the tank's floor (dp = 0.02 m, h = 2 dp): its density
    stays below rho0 (self, three neighbours and the wall's half-space), so the density solver never pushes;
    the contact pass lets no fluid particle close within 0.75 dp (1.06 sqrt(2) dp / 2) of a wall particle.
    Measured: lowest particle 0.24 dp above the floor face, none escaped; bound: at or above the face (without
    the contact pass the droplet sinks through the wall layers and leaves the domain)."""
    scene = _tank(0.02)
    scene.fluid_blocks[0].min, scene.fluid_blocks[0].max = [0.18, 0.3], [0.22, 0.34]
    scene.fluid_blocks[0].velocity = [0.0, -3.0]
    sim = Simulation(scene, device=device)
    sim.advance_to(0.15)
    y = sim.fluid()["position"][:, 1]
    print(f"lowest {y.min() / 0.02:.3f} dp, escaped {len(sim.escaped)}")
    assert not sim.escaped and y.min() >= 0.0


def test_spray_is_left_alone(device):
    """Two lone particles meeting head on at 2 m/s each, no gravity (dp = 0.02 m, h = 2 dp). Each has one
    neighbour: a Jacobi diagonal far below a full lattice's, which let the divergence solver throw a 3D droplet
    at 130 m/s. The factor's diagonal is floored (rho / alpha = fluid_coupling, checked to 1e-5), and the
    divergence solver leaves alone particles below 0.9 rho0, so they keep their speed: measured 2.000 m/s
    after 0.05 s, bound 1.98 (with the solver acting on them: 0.17 m/s)."""
    scene = _tank(0.02)
    scene.gravity = [0.0, 0.0]
    scene.fluid_blocks[0].min, scene.fluid_blocks[0].max = [0.1, 0.4], [0.12, 0.42]
    scene.fluid_blocks[0].velocity = [2.0, 0.0]
    scene.fluid_blocks.append(type(scene.fluid_blocks[0])(**vars(scene.fluid_blocks[0])))
    scene.fluid_blocks[1].min, scene.fluid_blocks[1].max = [0.16, 0.4], [0.18, 0.42]
    scene.fluid_blocks[1].velocity = [-2.0, 0.0]
    sim = Simulation(scene, device=device)
    s = sim.scheme
    assert sim.n_fluid == 2
    fluid = s.sorted.rec.x_rho.numpy()[: s.n_active, 3] > 0.0
    diagonal = s.rho.numpy()[: s.n_active][fluid] / s.alpha.numpy()[: s.n_active][fluid]
    assert np.allclose(diagonal, s._in.fluid_coupling, rtol=1.0e-5), (diagonal, s._in.fluid_coupling)
    slowest = math.inf
    while sim.time < 0.05:
        sim.step()
        slowest = min(slowest, float(np.min(np.linalg.norm(sim.fluid()["velocity"], axis=1))))
    print(f"slowest {slowest:.3f} m/s")
    assert slowest > 1.98


def test_walls_carry_the_still_waters_weight(device):
    """Force probes read DFSPH's wall forces: on a still tank (H/20, h = 2 dp) the impulse of the vertical
    pressure force the fluid exerts on all wall particles over 1-2 s (every step's force times its dt), against
    the water's weight per metre rho0 g H W = 1569.6 N/m times 1 s (the fluid's momentum barely changes, so the
    walls carry all of it): measured -0.13 %, bound 0.5 %; the horizontal impulse, 0 by symmetry: measured 1e-5
    of the weight, bound 1e-3. (A single step's force is noisy: the density solver corrects the step's density
    error in that step, so a short step carries a large force.)"""
    sim = Simulation(_tank(0.02), device=device)
    weight = 1000.0 * 9.81 * 0.4 * 0.4
    sim.advance_to(1.0)
    impulse, start = np.zeros(3), sim.time
    while sim.time < 2.0:
        dt = sim.step()
        force, _x = sim.wall_forces()
        impulse += force.sum(axis=0) * dt
    mean = impulse / (sim.time - start) / weight
    print(f"vertical {-mean[1] - 1.0:+.4f}, horizontal {mean[0]:+.2e}")
    assert abs(-mean[1] - 1.0) < 0.005
    assert abs(mean[0]) < 1.0e-3


@pytest.mark.parametrize("case", ["dam_break_2d", "taylor_green_2d"])
def test_listed_passes_match_the_cell_loop(device, case, monkeypatch):
    """A step's passes over the neighbour list (kernels.neighbours.listed_kernel) sum the same pairs in the same
    order as the cell loop, so ten steps of a dam break (closed walls, a/20) and of Taylor-Green (periodic, L/20)
    end in the same positions and velocities to the bit, also when the list starts too narrow (LIST_SLACK 0.2)
    and is rebuilt as wide as the most crowded particle; its counts (self included, a boundary particle's fluid
    neighbours only) match a brute-force count within the support."""
    import warp_sph.schemes.dfsph as dfsph

    def run(devices, slack=dfsph.LIST_SLACK):
        monkeypatch.setattr(dfsph, "LIST_DEVICES", devices)
        monkeypatch.setattr(dfsph, "LIST_SLACK", slack)
        scene = load_scene(scene_file(case))
        scene.solver.scheme = "dfsph"
        scene.output.formats, scene.probes = [], []
        scene.particle_spacing = 0.05715 / 20 if case == "dam_break_2d" else 0.05
        sim = Simulation(scene, device=device)
        for _ in range(10):
            sim.step()
        return sim

    cells = run(())
    assert not cells.scheme.listed
    for slack in (1.5, 0.2):
        listed = run(("cpu", "cuda"), slack)
        assert listed.scheme.listed
        for key in ("position", "velocity"):
            np.testing.assert_array_equal(listed.fluid()[key], cells.fluid()[key])
    nb = listed.scheme.neighbours
    width = nb.width
    count = nb.count.numpy()[: listed.scheme.n_active]
    assert count.max() == width  # rebuilt to the most crowded particle's count (slack 0.2 < 1)
    if case == "dam_break_2d":
        x = listed.scheme.sorted.rec.x_rho.numpy()[: listed.scheme.n_active, :3].astype(np.float64)
        r2 = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=2)
        support = float(listed.scheme.consts.kernel.support)
        # a boundary particle lists its fluid neighbours only
        fluid = listed.scheme.sorted.rec.x_rho.numpy()[: listed.scheme.n_active, 3] > 0.0
        listable = fluid[:, None] | fluid[None, :]
        brute = np.sum((r2 < support**2) & listable, axis=1)
        # float32 positions: a pair within 1e-6 of the support may fall either side
        near = np.sum((np.abs(np.sqrt(r2) - support) < 1e-6 * support) & listable, axis=1)
        assert np.all(np.abs(count - brute) <= near)
