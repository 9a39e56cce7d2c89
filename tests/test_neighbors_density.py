"""Layer 2: the cell-list neighbour search equals brute force; summation density of a lattice is rho0."""

import math

import numpy as np
import pytest
import warp as wp
from warp_sph.kernels import constants as kc
from warp_sph.kernels import neighbours as kn
from warp_sph.kernels import wcsph as kw

from warp_sph.cells import CellList, list_neighbours
from warp_sph.model import Model, sph_constants
from warp_sph.scene import load_scene
from warp_sph.smoothing import KERNELS, kernel_params


def _brute_force(pts, radius, period):
    """Pairs closer than ``radius`` (nearest image along axes with period > 0), self excluded."""
    d = pts[:, None, :] - pts[None, :, :]
    for a in range(3):
        if period[a] > 0:
            d[..., a] -= period[a] * np.round(d[..., a] / period[a])
    return (np.linalg.norm(d, axis=2) < radius) & ~np.eye(len(pts), dtype=bool)


def _check_listing(cl, pts, radius, period, device):
    cl.build(wp.array(pts, dtype=wp.vec3, device=device))
    perm = cl.perm.numpy()
    count, index = list_neighbours(cl, wp.array(pts[perm], dtype=wp.vec3, device=device), radius)
    expected = _brute_force(pts, radius, period)
    assert count.max() <= index.shape[1]
    # Sorted slot s holds particle perm[s]; map the found slots back to particle indices.
    assert np.array_equal(count, expected[perm].sum(axis=1))
    for s_ in range(len(pts)):
        assert set(perm[index[s_, : count[s_]]].tolist()) == set(np.flatnonzero(expected[perm[s_]]).tolist())
    assert np.array_equal(np.sort(perm), np.arange(len(pts)))
    start = cl.cell_start.numpy()
    assert start[0] == 0 and start[-1] == len(pts) and np.all(np.diff(start) >= 0)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_neighbour_loop_equals_brute_force(dim, k, device):
    """The neighbour loop every pass runs (closed-grid variant: cell sort, per-row trimmed ranges) finds
    exactly the pairs closer than the radius, for cells of support/k with k = 1, 2, 3, 4 (every grid the cell
    list can choose), including particles outside the grid's nominal box (clamped into its edge cells)."""
    rng = np.random.default_rng(dim + 10 * k)
    n = 1500
    pts = np.zeros((n, 3), np.float32)
    pts[:, :dim] = rng.uniform(-0.3, 0.7, size=(n, dim))  # negative coordinates too
    radius = 0.08 if dim == 3 else 0.05
    lower, upper = np.zeros(3), np.zeros(3)
    lower[:dim], upper[:dim] = -0.2, 0.6  # some points lie beyond the grid's box
    cl = CellList(lower, upper, radius, n, dim, device, cells_per_support=k)
    assert cl.cells_per_support == k and not cl.grid.periodic
    _check_listing(cl, pts, radius, np.zeros(3), device)


def _lattice_model(dim, dp, h, support, rho0=1000.0):
    m = int(math.ceil(support / dp)) + 3
    ax = (np.arange(-m, m + 1)) * dp
    grids = np.meshgrid(*([ax] * dim), indexing="ij")
    pts = np.zeros((grids[0].size, 3), np.float32)
    for a in range(dim):
        pts[:, a] = grids[a].ravel()
    return pts, Model(
        x=pts,
        v=np.zeros_like(pts),
        rho=np.full(len(pts), rho0, np.float32),
        n_fluid=len(pts),
        dimensions=dim,
        dp=dp,
        h=h,
        support=support,
        mass=rho0 * dp**dim,
        rho0=rho0,
        c0=10.0,
        b_tait=rho0 * 100.0 / 7.0,
        gravity=np.zeros(3),
        up_axis=dim - 1,
        domain_min=np.full(3, -1e30),
        domain_max=np.full(3, 1e30),
        fluid_height=1.0,
    )


@pytest.mark.parametrize("name", list(KERNELS))
@pytest.mark.parametrize("dim", [2, 3])
def test_summation_density_of_lattice_is_rho0(name, dim, device):
    """rho_i = sum_j m W_ij with m = rho0 dp^d equals rho0 (sum_j dp^d W_ij) for interior particles.

    At each kernel's default h/dp (1.3 for the 2h-support kernels) on a lattice through the particle:
    B-splines and Lucy within 5e-3 (reference README: about 5e-3 for h/dx >= 1.2); Wendland kernels are
    smoother and sum less exactly on a lattice (README: 1e-2 needs h/dx >= 1.5): measured 8.5e-3 to
    1.05e-2 at 1.3, so 1.2e-2.
    """
    dp = 0.01
    info = KERNELS[name]
    h = info.default_ratio * dp
    pts, model = _lattice_model(dim, dp, h, info.support * h)
    # The schema's defaults for every other solver setting.
    cfg = load_scene(
        {
            "dimensions": 2,
            "particle_spacing": 1.0,
            "domain": {"min": [0.0, 0.0], "max": [1.0, 1.0]},
            "fluid_blocks": [{"min": [0.0, 0.0], "max": [1.0, 1.0]}],
            "time": {"end": 1.0},
            "solver": {
                "kernel": name,
                "density_diffusion": 0.0,
                "artificial_viscosity": 0.0,
                "viscosity_model": "artificial",
                "sound_speed": 10.0,
            },
        }
    ).solver
    consts = sph_constants(model, cfg, 0.0)
    lo = np.zeros(3)
    hi = np.zeros(3)
    lo[:dim], hi[:dim] = pts[:, :dim].min(axis=0), pts[:, :dim].max(axis=0)
    cl = CellList(lo, hi, consts.kernel.support, len(pts), dim, device)
    cl.build(wp.array(pts, dtype=wp.vec3, device=device))
    perm = cl.perm.numpy()
    rec = kc.Records()
    rec.x_rho = wp.array(
        np.concatenate([pts[perm], np.ones((len(pts), 1), np.float32)], axis=1), dtype=wp.vec4, device=device
    )
    rec.v_p = rec.x_rho
    reach = wp.zeros(1, dtype=float, device=device)
    # floor 0: the unclamped sum (the scheme clamps at rho0 from below), so errors of either sign show.
    inputs = kw.DensityInputs()
    inputs.floor = 0.0
    outputs = kw.DensityOutputs()
    outputs.rho = wp.zeros(len(pts), dtype=float, device=device)
    kn.launch(kw.DENSITY, cl, reach, consts, rec, inputs, outputs, device)
    rho = outputs.rho
    centre = int(np.flatnonzero(perm == np.argmin(np.linalg.norm(pts, axis=1)))[0])
    tol = 1.2e-2 if name.startswith("wendland") else 5e-3
    assert abs(rho.numpy()[centre] / 1000.0 - 1.0) < tol
    assert kernel_params(name, dim, h).support == pytest.approx(consts.kernel.support)


@pytest.mark.parametrize("dim,axes", [(2, "x"), (2, "xy"), (3, "xz")])
@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_periodic_neighbour_loop_equals_brute_force_nearest_image(dim, axes, k, device):
    """Along periodic axes the neighbour loop's periodic variant must find the pairs closer than the radius
    through the domain's faces, by the nearest image: |r - L round(r / L)| per periodic axis (brute force),
    for cells of support/k, k = 1, 2, 3, 4."""
    rng = np.random.default_rng(7 + k)
    n = 1200
    length = np.array([0.5, 0.4, 0.45])
    pts = np.zeros((n, 3), np.float32)
    pts[:, :dim] = rng.uniform(0.0, 1.0, size=(n, dim)) * length[:dim]
    radius = 0.06
    period = np.array([length[a] if "xyz"[a] in axes else 0.0 for a in range(3)])
    lower, upper = np.zeros(3), np.zeros(3)
    upper[:dim] = length[:dim]
    cl = CellList(lower, upper, radius, n, dim, device, period=period, cells_per_support=k)
    assert cl.grid.periodic
    _check_listing(cl, pts, radius, period, device)


def test_too_short_period_is_refused():
    with pytest.raises(ValueError, match="periodic axis x"):
        CellList(np.zeros(3), np.array([0.1, 1.0, 0.0]), 0.06, 100, 2, "cpu", period=np.array([0.1, 0.0, 0.0]))
