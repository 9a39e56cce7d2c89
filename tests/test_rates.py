"""Layer 2b: the WCSPH rates pass and the integrators against a brute-force NumPy evaluation of their equations.

The device passes run the cell-list neighbour loop; the reference here loops over all pairs in float64, so
a neighbour missed by the loop, a term left out, or a scheme option ignored shows as a difference far
above fp32 round-off. The configuration is disordered on purpose (jittered lattice, random velocities and
densities), so no term cancels by symmetry.
"""

import math

import numpy as np
import pytest

from tests.test_cli_api import TINY, _set
from warp_sph.scene import load_scene
from warp_sph.simulation import Simulation

RHO0 = 1000.0


def _wendland_c2_dwdr(r, h, dim):
    """dW/dr of Wendland C2 (support 2h): W = alpha_d / h^d (1 - q/2)^4 (2q + 1), alpha_2 = 7/(4 pi),
    alpha_3 = 21/(16 pi); dW/dr = alpha_d / h^(d+1) (-5 q (1 - q/2)^3)."""
    alpha = 7.0 / (4.0 * math.pi) if dim == 2 else 21.0 / (16.0 * math.pi)
    q = r / h
    return np.where(q < 2.0, alpha / h ** (dim + 1) * (-5.0 * q * np.clip(1.0 - 0.5 * q, 0.0, None) ** 3), 0.0)


def _reference_rates(x, v, rho, fluid, sim, period=None):
    """drho/dt, dv/dt and the stable-step bound of every particle (equations of kernels/wcsph.py), float64."""
    m, s = sim.model, sim.scene.solver
    d = m.dimensions
    h_k, hs = m.h, m.half_support
    c0, b = m.c0, m.b_tait
    mass, g = m.mass, m.gravity.astype(np.float64) + m.body_force
    eta2, eta2_l = 0.01 * hs * hs, 0.01 * m.dp**2
    p_b = s.background_pressure
    p = b * ((rho / RHO0) ** 7 - 1.0) + p_b
    c = c0 * (rho / RHO0) ** 3
    rij = x[:, None, :] - x[None, :, :]
    if period is not None:
        for a in range(3):
            if period[a] > 0:
                rij[..., a] -= period[a] * np.round(rij[..., a] / period[a])
    r = np.linalg.norm(rij, axis=2)
    pair = (r < m.support) & (r > 0) & (fluid[:, None] | fluid[None, :])
    rs = np.where(pair, r, 1.0)
    dw = np.where(pair, _wendland_c2_dwdr(rs, h_k, d), 0.0)
    grad = rij * (dw / rs)[..., None]
    vij = v[:, None, :] - v[None, :, :]
    drho = mass * np.einsum("ijk,ijk->ij", vij, grad)
    ff = pair & fluid[:, None]  # i fluid
    delta = s.density_diffusion
    model = s.density_diffusion_model if delta > 0 else "none"
    if model != "none":
        drho_ji = rho[None, :] - rho[:, None]
        if model == "fourtakas":
            drho_ji = drho_ji - RHO0 / c0**2 * np.einsum("k,ijk->ij", g - m.body_force, -rij)
        diff = 2 * delta * hs * c0 * drho_ji * (-rs * dw) / (rs**2 + eta2) * mass / rho[None, :]
        drho = drho + np.where(ff & fluid[None, :], diff, 0.0)
    vr = np.einsum("ijk,ijk->ij", vij, rij)
    mu = hs * vr / (rs**2 + eta2)
    pij = p[:, None] / rho[:, None] ** 2 + p[None, :] / rho[None, :] ** 2
    if s.viscosity_model == "artificial":
        cij = 0.5 * (c[:, None] + c[None, :])
        pij = pij - np.where(vr < 0, s.artificial_viscosity * cij * mu / (0.5 * (rho[:, None] + rho[None, :])), 0.0)
    acc = -np.einsum("ij,ijk->ik", np.where(ff, mass * pij, 0.0), grad)
    if s.viscosity_model == "laminar":
        nu = sim.scene.material.viscosity
        coef = mass * nu * (rho[:, None] + rho[None, :]) / (rho[:, None] * rho[None, :]) * rs * dw / (rs**2 + eta2_l)
        acc = acc + np.einsum("ij,ijk->ik", np.where(ff, coef, 0.0), vij)
    acc[fluid] += g
    mu_max = np.where(ff, np.abs(mu), 0.0).max(axis=1)
    dt = np.minimum(np.sqrt(hs / np.maximum(np.linalg.norm(acc, axis=1), 1e-20)), hs / (c + mu_max))
    return drho.sum(axis=1), acc, dt[fluid].min()


def _disordered(sim, seed=3):
    """Jitters the fluid by up to 0.2 dp, gives it random velocities (0.1 c0 / 10) and densities (+-0.5 %),
    and leaves walls as built; uploads the state and returns its host copy."""
    rng = np.random.default_rng(seed)
    m = sim.model
    n_f, d = m.n_fluid, m.dimensions
    x = m.x.astype(np.float64).copy()
    v = np.zeros_like(x)
    rho = m.rho.astype(np.float64).copy()
    x[:n_f, :d] += rng.uniform(-0.2, 0.2, (n_f, d)) * m.dp
    v[:n_f, :d] = rng.normal(0.0, 0.01 * m.c0, (n_f, d))
    rho[:n_f] *= 1.0 + rng.uniform(-0.005, 0.005, n_f)
    sim.state.upload(x, v, rho)
    return x, v, rho


def _device_rates(sim):
    """The scheme's rates of its current state, in original particle order."""
    s = sim.scheme
    s._dt_bound.fill_(1.0e30)
    s.sort(sim.state)
    s.rates(s.sorted.rec)
    order = np.argsort(s.sorted.ids.numpy())
    return s.drhodt.numpy()[order], s.dvdt.numpy()[order], float(s._dt_bound.numpy()[0])


OPTIONS = [
    {},
    {"density_diffusion_model": "molteni"},
    {"density_diffusion": 0.0},
    {"viscosity_model": "laminar"},
    {"background_pressure": 2.0e3},
    {"kernel": "wendland_c2", "smoothing_ratio": 2.0},
]


@pytest.mark.parametrize("option", OPTIONS, ids=lambda o: "-".join(f"{k}={v}" for k, v in o.items()) or "default")
def test_rates_equal_brute_force(option, device, tmp_path):
    """drho/dt and dv/dt of every particle (fluid and wall) and the stable-step bound equal the equations
    evaluated over all pairs in float64, for each scheme option: relative to the largest value, within
    1e-5 (fp32 sums of ~20 terms: measured up to 4.7e-6) for accelerations and density rates alike."""
    # c0 = 10 m/s (Mach 0.1 for the 1 m/s of the column's collapse); the disordered velocities scale with it.
    data = _set(TINY, "solver", dict(TINY["solver"], sound_speed=10.0, **option))
    data = _set(data, "material.viscosity", 1.0e-3)  # a laminar term well above round-off
    sim = Simulation(load_scene(data, base_dir=tmp_path), device=device)
    x, v, rho = _disordered(sim)
    fluid = np.arange(sim.model.n) < sim.n_fluid
    drho_ref, acc_ref, dt_ref = _reference_rates(x, v, rho, fluid, sim)
    drho, acc, dt = _device_rates(sim)
    err_rho = np.abs(drho - drho_ref).max() / np.abs(drho_ref).max()
    err_acc = np.abs(acc - acc_ref).max() / np.abs(acc_ref).max()
    print(f"{option}: drho/dt {err_rho:.2e}, dv/dt {err_acc:.2e}, dt {abs(dt / dt_ref - 1):.2e}")
    assert err_rho < 1e-5 and err_acc < 1e-5
    assert dt == pytest.approx(dt_ref, rel=1e-5)


def test_dry_rows_skipped_exactly(device, tmp_path):
    """Boundary particles skip rows of cells without fluid (their rates sum fluid neighbours only): the rates
    of every particle, walls included, are bit for bit those of a cell list that counts every particle as
    fluid (nothing skipped), and some wall particles have rows to skip (a wall above the water)."""
    data = _set(TINY, "solver", dict(TINY["solver"], sound_speed=10.0))
    sim = Simulation(load_scene(data, base_dir=tmp_path), device=device)
    _disordered(sim)
    s = sim.scheme
    drho, acc, dt = _device_rates(sim)
    # The bit per cell says whether the cell holds fluid: the cells of the sorted fluid particles.
    start, ids = s.cells.cell_start.numpy(), s.sorted.ids.numpy()
    n_cells = s.cells.n_cells
    cell_of = np.repeat(np.arange(n_cells), np.diff(start))
    wet = np.bincount(cell_of[ids < sim.n_fluid], minlength=n_cells) > 0
    bits = np.unpackbits(s.cells.fluid_cells.numpy().view(np.uint8), bitorder="little")[:n_cells].astype(bool)
    assert np.array_equal(bits, wet)
    assert np.count_nonzero((np.diff(start) > 0) & ~wet) > 0  # dry cells exist
    s._dt_bound.fill_(1.0e30)
    s.sort(sim.state)
    s.cells.build(sim.state.x)  # the same sort, every particle counted as fluid: no row is dry
    s.rates(s.sorted.rec)
    order = np.argsort(s.sorted.ids.numpy())
    assert np.array_equal(s.drhodt.numpy()[order], drho)
    assert np.array_equal(s.dvdt.numpy()[order], acc)
    assert float(s._dt_bound.numpy()[0]) == dt


def test_scan_ahead_loop_sums_the_same_pairs(device, tmp_path, monkeypatch):
    """The GPU's neighbour loop (``neighbour_kernel(..., scan_ahead=True)``: each thread reads on to its next
    neighbour before the pair) meets the same pairs in the same order as the plain loop, so on one device the rates
    are bit for bit equal: the CPU, which runs the plain loop, checks the GPU's code here."""
    from warp_sph.kernels import neighbours as kn

    data = _set(TINY, "solver", dict(TINY["solver"], sound_speed=10.0))
    sim = Simulation(load_scene(data, base_dir=tmp_path), device=device)
    _disordered(sim)
    results = []
    build = kn.neighbour_kernel
    for ahead in (False, True):
        monkeypatch.setattr(kn, "neighbour_kernel", lambda spec, periodic, _device, a=ahead: build(spec, periodic, a))
        results.append(_device_rates(sim))
    for a, b in zip(results[0], results[1], strict=True):
        assert np.abs(np.asarray(a)).max() > 0.0
        assert np.array_equal(a, b)


@pytest.mark.parametrize("kernel", ["wendland_c2", "cubic_spline"])
def test_fixed_shape_rates_equal_run_time_shape(kernel, device, tmp_path):
    """The rates pass with the kernel's shape compiled in (the GPU's, ``rates_pass(..., shape)``) gives the rates
    of the pass that reads the shape at run time (the CPU's): dW/dr = norm / h f'(r / h) either way, so they
    agree: bit for bit on the CPU, where the two compile to the same arithmetic (measured), and on the GPU to
    fp32 round-off of the sums, 1e-6 of the largest value (the compiler may order the folded arithmetic
    otherwise). The cubic spline has a branch at q = 1 that the Wendland kernel lacks."""
    from warp_sph.kernels import wcsph as kw

    from warp_sph.schemes.wcsph import scheme_options

    data = _set(TINY, "solver", dict(TINY["solver"], sound_speed=10.0, kernel=kernel, smoothing_ratio=1.5))
    sim = Simulation(load_scene(data, base_dir=tmp_path), device=device)
    _disordered(sim)
    s = sim.scheme
    options = scheme_options(sim.scene.solver)
    results = []
    for shape in (None, int(s.consts.kernel.shape)):
        s.rates_pass = kw.rates_pass(*options, shape)
        results.append(_device_rates(sim))
    for a, b in zip(results[0], results[1], strict=True):
        scale = np.abs(np.asarray(a)).max()
        assert scale > 0.0
        if device == "cpu":
            assert np.array_equal(a, b)
        else:
            assert np.abs(np.asarray(a) - np.asarray(b)).max() <= 1e-6 * scale


@pytest.mark.parametrize(
    "option", [{}, {"viscosity_model": "laminar", "boundary_model": "adami"}], ids=["dynamic", "adami"]
)
def test_wall_forces_balance_the_fluid(option, device, tmp_path):
    """Newton's third law between fluid and walls: fluid-fluid pair forces cancel, so the forces the fluid
    exerts on the walls (force probes' pass) sum to -sum_f m (dv_f/dt - g), the fluid's total acceleration by
    the walls (rates pass), within fp32 round-off: 1e-7 of the sum of |m a| (measured 4.8e-8 with dynamic
    walls, 2.2e-8 with Adami walls and laminar viscosity)."""
    data = _set(TINY, "solver", dict(TINY["solver"], sound_speed=10.0, **option))
    data = _set(data, "material.viscosity", 1.0e-3)
    sim = Simulation(load_scene(data, base_dir=tmp_path), device=device)
    _disordered(sim)
    _drho, acc, _ = _device_rates(sim)
    m = sim.model
    fluid_push = -(m.mass * (acc[: sim.n_fluid].astype(np.float64) - m.gravity)).sum(axis=0)
    walls = sim.scheme.boundary_forces(sim.state).sum(axis=0)
    scale = m.mass * np.abs(acc[: sim.n_fluid]).sum()
    print(option, walls, fluid_push, np.abs(walls - fluid_push).max() / scale)
    assert np.abs(walls).max() > 1e-3 * scale  # the walls do push
    assert np.abs(walls - fluid_push).max() < 1e-7 * scale


def test_periodic_rates_equal_brute_force(device):
    """The periodic variant of the rates pass: a doubly periodic box of disordered fluid, with nearest-image
    distances in the reference. Same bounds as the closed variant."""
    scene = load_scene(
        {
            "dimensions": 2,
            "particle_spacing": 0.05,
            "periodic": ["x", "y"],
            "domain": {"min": [0.0, 0.0], "max": [0.6, 0.5]},
            "gravity": [0.0, -1.0],
            "solver": {"sound_speed": 10.0, "background_pressure": 1.0e3},
            "fluid_blocks": [{"min": [0.0, 0.0], "max": [0.6, 0.5]}],
            "time": {"end": 0.05},
        }
    )
    sim = Simulation(scene, device=device)
    x, v, rho = _disordered(sim)
    x[:, :2] = np.mod(x[:, :2], [0.6, 0.5])
    sim.state.upload(x, v, rho)
    fluid = np.ones(sim.model.n, bool)
    drho_ref, acc_ref, _ = _reference_rates(x, v, rho, fluid, sim, period=sim.model.period)
    drho, acc, _ = _device_rates(sim)
    assert np.abs(drho - drho_ref).max() / np.abs(drho_ref).max() < 1e-5
    assert np.abs(acc - acc_ref).max() / np.abs(acc_ref).max() < 1e-5


def test_verlet_step_follows_its_update(device, tmp_path):
    """One (non-Euler) Verlet step from a state with history: v^{n+1} = v^{n-1} + 2 dt a^n,
    rho^{n+1} = rho^{n-1} + 2 dt D^n, x^{n+1} = x^n + dt v^n + dt^2 a^n / 2 for fluid particles, with a^n and
    D^n the rates of the state before the step; the new history holds v^n and rho^n."""
    data = _set(TINY, "solver", dict(TINY["solver"], integrator="verlet"))
    sim = Simulation(load_scene(data, base_dir=tmp_path), device=device)
    sim.advance_to(0.01)
    s = sim.scheme
    while s.steps_taken % 40 == 0:  # the next step must not be a first-order one
        sim.step()
    st = sim.state
    order = np.argsort(st.ids.numpy())
    x0, v0, rho0 = (a.numpy()[order].astype(np.float64) for a in (st.x, st.v, st.rho))
    v_prev, rho_prev = (a.numpy()[order].astype(np.float64) for a in (st.v_prev, st.rho_prev))
    assert np.abs(v_prev - v0).max() > 0  # a real history
    drho, acc, _ = _device_rates(sim)
    dt = 0.5 * sim.dt
    s.step(st, st, dt)
    order = np.argsort(st.ids.numpy())
    x1, v1, rho1 = (a.numpy()[order].astype(np.float64) for a in (st.x, st.v, st.rho))
    f = slice(0, sim.n_fluid)
    np.testing.assert_allclose(v1[f], (v_prev + 2 * dt * acc)[f], rtol=0, atol=1e-6)
    np.testing.assert_allclose(rho1[f], (rho_prev + 2 * dt * drho)[f], rtol=2e-7)
    np.testing.assert_allclose(x1[f], (x0 + dt * v0 + 0.5 * dt * dt * acc)[f], rtol=0, atol=1e-7)
    np.testing.assert_array_equal(st.v_prev.numpy()[order], v0.astype(np.float32))
    np.testing.assert_array_equal(st.rho_prev.numpy()[order], rho0.astype(np.float32))


def test_summation_density_is_the_sum_of_the_kernel(device, tmp_path):
    """With ``density_model: summation`` every step leaves rho_i = max(rho0, sum_j m W_ij) (self included) for
    the new positions, within fp32 round-off (the continuity density differs by about 1 %)."""
    data = _set(TINY, "solver", dict(TINY["solver"], density_model="summation"))
    sim = Simulation(load_scene(data, base_dir=tmp_path), device=device)
    sim.advance_to(0.02)
    m = sim.model
    st = sim.state
    x = st.x.numpy().astype(np.float64)
    r = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    q = r / m.h
    w = 7.0 / (4.0 * math.pi * m.h**2) * np.clip(1.0 - 0.5 * q, 0.0, None) ** 4 * (2.0 * q + 1.0)
    expected = np.maximum(m.mass * w.sum(axis=1), RHO0)
    rho = st.rho.numpy()
    assert np.abs(rho / expected - 1.0).max() < 1e-5
    assert np.abs(expected / RHO0 - 1.0).max() > 1e-3  # the sum is not trivially rho0
