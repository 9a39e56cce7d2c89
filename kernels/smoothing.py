"""Smoothing kernels W(r, h) and their radial derivatives, as Warp device functions.

Each kernel is written as ``W(r, h) = alpha_d / h^d * f(q)`` with ``q = r / h``. The device code evaluates
only the shape ``f(q)`` and ``df/dq``; the normalisation ``alpha_d`` (exact values, see
``warp_sph.smoothing``) is computed once on the host and passed in :class:`KernelParams`, so one
compiled function serves every kernel and dimension. The GPU's rates pass fixes the shape at compile time
(:func:`kernel_dwdr_fixed`): there the branch on the shape id cost 6-7 % of the pass (H200, SPHERIC Test 2 at
dp = 0.006 m, fast math); on the CPU one variant for every kernel saves compile time.

Shapes (q = r/h):
    LUCY            (1 + 3q)(1 - q)^3,                         q < 1   (Lucy 1977)
    CUBIC           2/3 - q^2 + q^3/2 (q < 1), (2 - q)^3/6     q < 2   (Monaghan & Lattanzio 1985)
    QUARTIC         (5/2 - q)^4 - 5(3/2 - q)^4 + 10(1/2 - q)^4 q < 5/2 (Morris 1996, terms where positive)
    QUINTIC         (3 - q)^5 - 6(2 - q)^5 + 15(1 - q)^5       q < 3   (Morris 1996, terms where positive)
    WENDLAND_C2     (1 - q/2)^4 (2q + 1)                       q < 2   (Wendland 1995, 2D/3D)
    WENDLAND_C2_1D  (1 - q/2)^3 (3q/2 + 1)                     q < 2   (1D function of the same smoothness)
    WENDLAND_C4     (1 - q/2)^6 (35q^2/12 + 3q + 1)            q < 2   (2D/3D)
    WENDLAND_C4_1D  (1 - q/2)^5 (2q^2 + 5q/2 + 1)              q < 2   (1D)
"""

import warp as wp

LUCY = wp.constant(0)
CUBIC = wp.constant(1)
QUARTIC = wp.constant(2)
QUINTIC = wp.constant(3)
WENDLAND_C2 = wp.constant(4)
WENDLAND_C2_1D = wp.constant(5)
WENDLAND_C4 = wp.constant(6)
WENDLAND_C4_1D = wp.constant(7)


@wp.struct
class KernelParams:
    """A smoothing kernel bound to a smoothing length and a dimension.

    Attributes:
        shape: Shape id (one of the module constants).
        h: Smoothing length [m].
        support: Support radius [m]; W = 0 for r >= support.
        norm: alpha_d / h^d [1/m^d], so that W = norm * f(r/h).
    """

    shape: int
    h: float
    support: float
    norm: float


@wp.func
def _pos(x: float):
    return wp.max(x, 0.0)


@wp.func
def shape_value(shape: int, q: float):
    """Dimensionless shape f(q); zero outside the support."""
    if shape == LUCY:
        a = _pos(1.0 - q)
        return (1.0 + 3.0 * q) * a * a * a
    if shape == CUBIC:
        if q < 1.0:
            return 2.0 / 3.0 - q * q + 0.5 * q * q * q
        a = _pos(2.0 - q)
        return a * a * a / 6.0
    if shape == QUARTIC:
        a = _pos(2.5 - q)
        b = _pos(1.5 - q)
        c = _pos(0.5 - q)
        a2 = a * a
        b2 = b * b
        c2 = c * c
        return a2 * a2 - 5.0 * b2 * b2 + 10.0 * c2 * c2
    if shape == QUINTIC:
        a = _pos(3.0 - q)
        b = _pos(2.0 - q)
        c = _pos(1.0 - q)
        a2 = a * a
        b2 = b * b
        c2 = c * c
        return a2 * a2 * a - 6.0 * b2 * b2 * b + 15.0 * c2 * c2 * c
    a = _pos(1.0 - 0.5 * q)
    if shape == WENDLAND_C2:
        a2 = a * a
        return a2 * a2 * (2.0 * q + 1.0)
    if shape == WENDLAND_C2_1D:
        return a * a * a * (1.5 * q + 1.0)
    if shape == WENDLAND_C4:
        a3 = a * a * a
        return a3 * a3 * ((35.0 / 12.0) * q * q + 3.0 * q + 1.0)
    # WENDLAND_C4_1D
    a2 = a * a
    return a2 * a2 * a * (2.0 * q * q + 2.5 * q + 1.0)


@wp.func
def shape_derivative(shape: int, q: float):
    """df/dq; zero outside the support (all shapes are at least C1 there)."""
    if shape == LUCY:
        a = _pos(1.0 - q)
        return -12.0 * q * a * a
    if shape == CUBIC:
        if q < 1.0:
            return q * (1.5 * q - 2.0)
        a = _pos(2.0 - q)
        return -0.5 * a * a
    if shape == QUARTIC:
        a = _pos(2.5 - q)
        b = _pos(1.5 - q)
        c = _pos(0.5 - q)
        return -4.0 * a * a * a + 20.0 * b * b * b - 40.0 * c * c * c
    if shape == QUINTIC:
        a = _pos(3.0 - q)
        b = _pos(2.0 - q)
        c = _pos(1.0 - q)
        a2 = a * a
        b2 = b * b
        c2 = c * c
        return -5.0 * a2 * a2 + 30.0 * b2 * b2 - 75.0 * c2 * c2
    a = _pos(1.0 - 0.5 * q)
    if shape == WENDLAND_C2:
        return -5.0 * q * a * a * a
    if shape == WENDLAND_C2_1D:
        return -3.0 * q * a * a
    if shape == WENDLAND_C4:
        a2 = a * a
        return -(14.0 / 3.0) * q * (1.0 + 2.5 * q) * a2 * a2 * a
    # WENDLAND_C4_1D
    a2 = a * a
    return -3.5 * q * (1.0 + 2.0 * q) * a2 * a2


@wp.func
def kernel_w(k: KernelParams, r: float):
    """W(r, h) [1/m^d]."""
    if r >= k.support:
        return 0.0
    return k.norm * shape_value(k.shape, r / k.h)


@wp.func
def kernel_dwdr_fixed(k: KernelParams, r: float, shape: int):
    """dW/dr [1/m^(d+1)] for r below the support and ``k.shape == shape``. Given ``shape`` as a compile-time
    constant (``wp.static``, the GPU's rates pass), the shape's branch folds away."""
    return k.norm / k.h * shape_derivative(shape, r / k.h)


@wp.func
def kernel_dwdr(k: KernelParams, r: float):
    """dW/dr [1/m^(d+1)]; non-positive for every kernel offered."""
    if r >= k.support:
        return 0.0
    return kernel_dwdr_fixed(k, r, k.shape)


@wp.func
def kernel_grad(k: KernelParams, rij: wp.vec3, r: float):
    """grad_i W(|x_i - x_j|, h) for rij = x_i - x_j, r = |rij| [1/m^(d+1)]."""
    if r <= 1.0e-12 * k.h:
        return wp.vec3(0.0)
    return rij * (kernel_dwdr(k, r) / r)


@wp.kernel
def evaluate_kernel(
    k: KernelParams,
    offsets: wp.array[wp.vec3],
    w_out: wp.array[float],
    grad_out: wp.array[wp.vec3],
):
    """Evaluates W and grad W at offsets x_i - x_j (diagnostics, interpolation checks and tests)."""
    t = wp.tid()
    rij = offsets[t]
    r = wp.length(rij)
    w_out[t] = kernel_w(k, r)
    grad_out[t] = kernel_grad(k, rij, r)
