"""Layer 3: physics against analytic and experimental references, at resolutions that fit CI."""

import numpy as np
import pytest

from tests.conftest import SCENES
from warp_sph.references import load_csv, poiseuille_series
from warp_sph.scene import load_scene
from warp_sph.simulation import Simulation

G = 9.81
RHO0 = 1000.0


def _still_water(dp, depth=0.3, width=0.3):
    return load_scene(
        {
            "dimensions": 2,
            "particle_spacing": dp,
            "domain": {"min": [0.0, 0.0], "max": [width, 2 * depth]},
            "gravity": [0.0, -G],
            "fluid_blocks": [{"min": [0.0, 0.0], "max": [width, depth]}],
            "boundaries": [{"type": "tank", "min": [0.0, 0.0], "max": [width, 2 * depth], "open_top": True}],
            "time": {"end": 1.25},
        }
    )


# H/20.5 (the lattice's own mass) runs in the slow suite, to keep the default run within its 10 minutes.
@pytest.mark.parametrize(
    "dp", [pytest.param(0.015, id="H/20"), pytest.param(0.3 / 20.5, id="H/20.5", marks=pytest.mark.slow)]
)
def test_still_water_stays_still_and_hydrostatic(dp, device):
    """Tank of depth H = 0.3 m at dp = H/20, and at dp = H/20.5, which the block fills with 20 layers at H/20:
    the mass must be rho0 times that lattice's cell, 5 % more than rho0 dp^2 (measured per-particle mean error
    1.2 % at 1 s; 4.2 % with m = rho0 dp^2). Reference: p(y) = rho0 g (H - y) (hydrostatics).

    At 1 and 1.25 s (from about 6 sqrt(H/g), when the start-up transient of the lattice has passed). Single particles
    carry WCSPH's acoustic pressure noise, so the profile is compared as a probe sees it: the mean pressure
    of each layer of particles 2 dp thick against rho0 g (H - y) at the layer's mean height. Bounds: max
    speed 6 % of sqrt(g H), per-particle mean error 2 %, layer-mean error 5 % of rho0 g H (measured values
    are printed by ``-s``; the layer error, 1.8-3.3 %, is a slowly damped acoustic oscillation of the
    column). No particle may enter a wall; no particle may be lost or duplicated by the reordering (the
    particles have equal, constant masses, so this is mass conservation).
    """
    H = 0.3
    sim = Simulation(_still_water(dp, H), device=device)
    n0 = sim.n_fluid
    for t in (1.0, 1.25):
        sim.advance_to(t)
        f = sim.fluid()
        x, y = f["position"][:, 0], f["position"][:, 1]
        speed = np.linalg.norm(f["velocity"], axis=1)
        assert np.all(np.isfinite(f["position"])) and len(x) == n0
        assert speed.max() < 0.06 * np.sqrt(G * H)
        deep = y < H - 3 * dp  # below the free surface's truncated-kernel layer
        err = np.abs(f["pressure"] - RHO0 * G * (H - y))[deep] / (RHO0 * G * H)
        layer = np.floor(y / (2 * dp)).astype(int)
        layer_err = [
            abs(f["pressure"][layer == k].mean() - RHO0 * G * (H - y[layer == k].mean())) / (RHO0 * G * H)
            for k in np.unique(layer[deep])
        ]
        print(
            f"t={t}: speed {speed.max() / np.sqrt(G * H):.4f} sqrt(gH), p error mean {err.mean():.4f} "
            f"max {err.max():.4f}, layer max {max(layer_err):.4f}"
        )
        assert err.mean() < 0.02 and max(layer_err) < 0.05
        # Walls' inside faces at x = 0, x = 0.3 m, y = 0: fluid particles must stay inside.
        assert x.min() > 0.0 and x.max() < 0.3 and y.min() > 0.0
    # Particles are sorted and reordered every step: every original particle must still be there exactly once.
    assert np.array_equal(np.sort(sim.state.ids.numpy()), np.arange(sim.model.n))


def test_dam_break_front_against_mps_and_martin_moyce(device):
    """2D collapse of a column a x 2a (a = 0.05715 m) at dp = a/20, front Z = x_max / a against
    T = t sqrt(2 g / a), for 0.3 < T <= 2.5.

    References: the incompressible MPS computation of Koshizuka & Oka (1996), a converged inviscid front, and
    the experiment of Martin & Moyce (1952, Table 2), which lags every inviscid solver by 10-20 % (the gate's
    release delays the measured surge). Measured at this resolution: -4.9 % to -1.4 % from the MPS front
    (bound 8 %), -3.4 % to +14.7 % from the experiment (bound -5 % to +20 %); mean front speed dZ/dT over
    1.4 <= T <= 2.5 -0.6 % and -0.5 % from the references' (bound 3 %: a gravity 10 % too strong gives
    +6.7 %). One run, sampled at both references' times.
    """
    scene = load_scene(SCENES / "dam_break_2d.yaml")
    a = 0.05715
    scene.particle_spacing = a / 20
    scale = np.sqrt(2 * G / a)
    refs = {}
    for name in ("koshizuka_oka_1996_mps_front.csv", "martin_moyce_1952_front_n2_2.csv"):
        ref = load_csv(name)
        refs[name] = ref[(ref[:, 0] > 0.3) & (ref[:, 0] <= 2.55)]
    # One run, sampled at both references' times.
    times = np.unique(np.concatenate([ref[:, 0] for ref in refs.values()]))
    sim = Simulation(scene, device=device)
    front = {}
    for T in times:
        sim.advance_to(T / scale)
        front[T] = sim.fluid()["position"][:, 0].max() / a
    for name, bound in (("koshizuka_oka_1996_mps_front.csv", 0.08), ("martin_moyce_1952_front_n2_2.csv", None)):
        ref = refs[name]
        z = np.array([front[T] for T in ref[:, 0]])
        rel = (z - ref[:, 1]) / ref[:, 1]
        print(name, np.round(100 * rel, 2).tolist())
        if bound is not None:
            assert np.all(np.abs(rel) < bound), rel
        else:  # the experiment: the lead stays within the known 10-20 % band
            assert np.all(rel > -0.05) and np.all(rel < 0.20), rel
        sel = ref[:, 0] >= 1.4
        speed_sim = np.polyfit(ref[sel, 0], z[sel], 1)[0]
        speed_ref = np.polyfit(ref[sel, 0], ref[sel, 1], 1)[0]
        print(f"{name}: mean front speed {speed_sim / speed_ref - 1:+.2%} from the reference's")
        assert speed_sim == pytest.approx(speed_ref, rel=0.03)


def _cpu_backend_available():
    """Warp compiles CPU kernels with its bundled clang; a GPU-only install may leave it out."""
    import pathlib

    import warp as wp

    return any((pathlib.Path(wp.__file__).parent / "bin").glob("warp-clang*"))


@pytest.mark.skipif("cuda:0" not in __import__("tests.conftest").conftest.DEVICES, reason="needs a GPU")
@pytest.mark.skipif(not _cpu_backend_available(), reason="Warp's CPU code generator is not installed here")
@pytest.mark.parametrize("integrator", ["symplectic", "verlet"])
def test_cpu_and_gpu_agree(integrator):
    """The same scene on the CPU and the GPU: fp32 sums in another order differ by rounding only, so after
    0.05 s of a collapsing column (about 400 steps) positions agree within 1e-3 dp and velocities within
    1e-3 sqrt(g H) (measured differences are printed by -s)."""
    from tests.test_cli_api import TINY, _set

    data = _set(TINY, "solver", dict(TINY["solver"], integrator=integrator))
    out = {}
    for dev in ("cpu", "cuda:0"):
        sim = Simulation(load_scene(data), device=dev)
        sim.advance_to(0.05)
        out[dev] = sim.fluid()
    dx = np.abs(out["cpu"]["position"] - out["cuda:0"]["position"]).max()
    dv = np.abs(out["cpu"]["velocity"] - out["cuda:0"]["velocity"]).max()
    print(f"{integrator}: max |dx| = {dx:.3g} m, max |dv| = {dv:.3g} m/s")
    assert dx < 1e-3 * 0.01 and dv < 1e-3 * np.sqrt(G * 0.1)


def test_poiseuille_series_limits():
    """The reference itself: zero at rest (t = 0, to the series' truncation), the parabola F/(2 nu) y (L - y)
    once the transient has decayed, and zero on the plates at all times."""
    y = np.linspace(0.0, 1e-3, 41)
    steady = 2e-4 / (2 * 1e-6) * y * (1e-3 - y)
    assert np.max(np.abs(poiseuille_series(y, 0.0, 2e-4, 1e-6, 1e-3))) < 1e-3 * steady.max()
    np.testing.assert_allclose(poiseuille_series(y, 10.0, 2e-4, 1e-6, 1e-3), steady, atol=1e-12)
    assert np.all(np.abs(poiseuille_series(np.array([0.0, 1e-3]), 0.1, 2e-4, 1e-6, 1e-3)) < 1e-15)


def test_poiseuille_flow_against_series_solution(device):
    """scenes/poiseuille_2d.yaml at dp = L/20: periodic in x, body force F, laminar viscosity, h = 2 dp, plates
    of Adami wall particles (no-slip by mirrored velocities). Reference: the series solution above.

    Measured at this resolution: profile L2 error 0.41 % of v0 at t = 0.1 s, 0.56 % at 0.2 s, 0.79 % at
    steady state (t = 1 s; v_max = 1.008 v0). Bounds: the targets, 2 %, 2 %, 1 %. Particles must
    stay in the periodic domain.
    """
    scene = load_scene(SCENES / "poiseuille_2d.yaml")
    length, force, nu = 1e-3, 2e-4, 1e-6
    v0 = force * length**2 / (8 * nu)
    sim = Simulation(scene, device=device)
    for t, bound in ((0.1, 0.02), (0.2, 0.02), (1.0, 0.01)):
        sim.advance_to(t)
        f = sim.fluid()
        y, vx = f["position"][:, 1], f["velocity"][:, 0]
        err = np.sqrt(np.mean((vx - poiseuille_series(y, t, force, nu, length)) ** 2)) / v0
        print(f"t = {t}: L2 error {err:.4f} v0, v_max {vx.max() / v0:.4f} v0")
        assert err < bound
        x = f["position"][:, 0]
        assert x.min() >= 0.0 and x.max() < 5e-4 and len(x) == sim.n_fluid


def test_taylor_green_initial_field():
    """The taylor_green velocity field: u = -U cos(kx) sin(ky), v = U sin(kx) cos(ky), and its pressure
    p = -rho0 U^2/4 (cos 2kx + cos 2ky) in the initial density, k = 2 pi / L."""
    scene = load_scene(
        {
            "dimensions": 2,
            "particle_spacing": 0.05,
            "periodic": ["x", "y"],
            "domain": {"min": [0.0, 0.0], "max": [1.0, 1.0]},
            "solver": {"sound_speed": 20.0},
            "fluid_blocks": [
                {
                    "min": [0.0, 0.0],
                    "max": [1.0, 1.0],
                    "velocity_field": {"type": "taylor_green", "amplitude": 2.0, "wavelength": 1.0},
                }
            ],
            "time": {"end": 0.1},
        }
    )
    sim = Simulation(scene, device="cpu")
    f = sim.fluid()
    x, y = f["position"][:, 0].astype(float), f["position"][:, 1].astype(float)
    k = 2 * np.pi
    np.testing.assert_allclose(f["velocity"][:, 0], -2.0 * np.cos(k * x) * np.sin(k * y), atol=1e-5)
    np.testing.assert_allclose(f["velocity"][:, 1], 2.0 * np.sin(k * x) * np.cos(k * y), atol=1e-5)
    p = -1000.0 * 4.0 / 4 * (np.cos(2 * k * x) + np.cos(2 * k * y))
    np.testing.assert_allclose(f["pressure"], p, atol=0.5)
