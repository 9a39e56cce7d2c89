"""Layer 1: every smoothing kernel in every dimension integrates as a normalised kernel must.

References (for W(r, h) with support R = kappa h in d dimensions, S_d = 2, 2 pi, 4 pi):
    int W dV         = S_d int_0^R W(r) r^(d-1) dr = 1
    int x . grad W dV = S_d int_0^R r W'(r) r^(d-1) dr = -d      (integration by parts)
    int grad W dV    = 0                                          (W is radial)
The radial integrals use Gauss-Legendre quadrature on the pieces between the kernels' break points, exact
for these piecewise polynomials, so the only error is float32 rounding of W (about 1e-7 relative).
"""

import math

import numpy as np
import pytest
import warp as wp
from warp_sph.kernels import smoothing as ks

from warp_sph.smoothing import KERNELS, kernel_params

SURFACE = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}
CASES = [(name, dim) for name in KERNELS for dim in (1, 2, 3)]
H = 0.37  # an arbitrary smoothing length [m]: the checks must not depend on h = 1


def _random_directions(n, dim, rng):
    d = rng.normal(size=(n, 3))
    d[:, dim:] = 0.0
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _evaluate(k, offsets, device):
    x = wp.array(offsets.astype(np.float32), dtype=wp.vec3, device=device)
    w = wp.zeros(len(offsets), dtype=float, device=device)
    g = wp.zeros(len(offsets), dtype=wp.vec3, device=device)
    wp.launch(ks.evaluate_kernel, dim=len(offsets), inputs=[k, x], outputs=[w, g], device=device)
    return w.numpy().astype(np.float64), g.numpy().astype(np.float64)


def _radial_nodes(support):
    # Break points of every shape are multiples of h/2; 8 Gauss points per piece integrate degree 15 exactly.
    nodes, weights = np.polynomial.legendre.leggauss(8)
    edges = np.arange(0.0, support + 1e-12, 0.5 * H)
    r, wts = [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        r.append(0.5 * (b - a) * nodes + 0.5 * (a + b))
        wts.append(0.5 * (b - a) * weights)
    return np.concatenate(r), np.concatenate(wts)


@pytest.mark.parametrize("name,dim", CASES)
def test_normalisation_and_first_moment(name, dim, device):
    k = kernel_params(name, dim, H)
    r, wts = _radial_nodes(k.support)
    dirs = _random_directions(len(r), dim, np.random.default_rng(1))
    offsets = dirs * r[:, None]
    w, g = _evaluate(k, offsets, device)
    jac = SURFACE[dim] * r ** (dim - 1) * wts
    # int W dV = 1
    assert abs(np.sum(jac * w) - 1.0) < 1e-6
    # int x . grad W dV = -d
    x_dot_grad = np.sum(offsets * g, axis=1)
    assert abs(np.sum(jac * x_dot_grad) + dim) < 1e-6 * dim
    # grad W is radial: its component normal to x vanishes (so int grad W dV = 0 by symmetry)
    tangential = g - x_dot_grad[:, None] / r[:, None] ** 2 * offsets
    assert np.max(np.abs(tangential)) < 1e-5 * np.max(np.abs(g))


@pytest.mark.parametrize("name,dim", CASES)
def test_positive_compact_and_gradient_matches_finite_difference(name, dim, device):
    k = kernel_params(name, dim, H)
    rng = np.random.default_rng(2)
    n = 400
    r = rng.uniform(0.0, 1.5 * k.support, size=n)
    offsets = _random_directions(n, dim, rng) * r[:, None]
    w, g = _evaluate(k, offsets, device)
    assert np.all(w >= 0.0)
    assert np.all(w[r >= k.support] == 0.0) and np.all(g[r >= k.support] == 0.0)
    assert np.all(w[r < 0.99 * k.support] > 0.0)
    # Central difference of W along each axis, step eps: truncation O(eps^2), rounding O(1e-7 W / eps).
    eps = 1e-3 * H
    gmax = np.max(np.abs(g))
    for axis in range(dim):
        e = np.zeros(3)
        e[axis] = eps
        wp_, _ = _evaluate(k, offsets + e, device)
        wm_, _ = _evaluate(k, offsets - e, device)
        fd = (wp_ - wm_) / (2.0 * eps)
        assert np.max(np.abs(fd - g[:, axis])) < 2e-3 * gmax


@pytest.mark.parametrize("name", list(KERNELS))
def test_lattice_sums(name, device):
    """On a lattice of spacing dp at the default h/dp: sum dp^d W ~ 1 and sum dp^d grad W ~ 0 (3D).

    The lattice is shifted by a sub-cell offset so the gradient sum is not zero by symmetry alone. These are
    discretisation errors of the lattice, not of the kernel: measured at the defaults, |sum dp^3 W - 1| is at
    most 2.5e-3 (Wendland C4 at h = 1.3 dp) and h |sum dp^3 grad W| at most 2.3e-2 (Wendland C2 at 1.3 dp;
    B-splines 1e-4 to 1.3e-2). The bounds below leave a factor of about 1.3 to 2 over those.
    """
    info = KERNELS[name]
    dp = 0.01
    h = info.default_ratio * dp
    k = kernel_params(name, 3, h)
    m = int(math.ceil(k.support / dp)) + 1
    ax = np.arange(-m, m + 1) * dp
    pts = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), axis=-1).reshape(-1, 3)
    pts += np.array([0.31, -0.17, 0.05]) * dp
    w, g = _evaluate(k, pts, device)
    assert abs(np.sum(w) * dp**3 - 1.0) < 5e-3
    assert np.max(np.abs(np.sum(g, axis=0) * dp**3)) * h < 3e-2
