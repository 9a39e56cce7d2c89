"""Device side of warp_sph: every Warp ``@wp.func`` and ``@wp.kernel`` lives in this package.

Installed as the subpackage ``warp_sph.kernels``. The modules are kept few on purpose: Warp compiles one
module per Python file on first use (seconds each on the CPU), so a cold CI run pays per module.
"""
