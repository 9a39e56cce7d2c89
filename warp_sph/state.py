"""Particle state on a Warp device."""

import numpy as np
import warp as wp


class State:
    """Positions, velocities and densities of every particle, in the scheme's (cell-sorted) order.

    Attributes:
        x: wp.array[wp.vec3], shape (n,), position [m]; z = 0 in 2D.
        v: wp.array[wp.vec3], shape (n,), velocity [m/s]; zero for boundary particles.
        rho: wp.array[float], shape (n,), density [kg/m^3].
        ids: wp.array[int], shape (n,): each particle's original index (fluid below n_fluid).
        v_prev: wp.array[wp.vec3] or None: velocity one step earlier (Verlet scheme) [m/s].
        rho_prev: wp.array[float] or None: density one step earlier (Verlet scheme) [kg/m^3].
    """

    def __init__(self, n: int, device, previous: bool = False):
        self.x = wp.zeros(n, dtype=wp.vec3, device=device)
        self.v = wp.zeros(n, dtype=wp.vec3, device=device)
        self.rho = wp.zeros(n, dtype=float, device=device)
        self.ids = wp.zeros(n, dtype=int, device=device)
        self.v_prev = wp.zeros(n, dtype=wp.vec3, device=device) if previous else None
        self.rho_prev = wp.zeros(n, dtype=float, device=device) if previous else None

    def arrays(self) -> dict:
        """The state's arrays by name (the ``*_prev`` ones only when present), as checkpoints store them."""
        out = {"x": self.x, "v": self.v, "rho": self.rho, "ids": self.ids}
        if self.v_prev is not None:
            out.update(v_prev=self.v_prev, rho_prev=self.rho_prev)
        return out

    @property
    def nbytes(self) -> int:
        """Device memory of the state's arrays [bytes]."""
        return sum(wp.types.type_size_in_bytes(a.dtype) * a.size for a in self.arrays().values())

    def upload(self, x: np.ndarray, v: np.ndarray, rho: np.ndarray, ids=None, previous=None):
        """Copies host arrays (n, 3), (n, 3), (n,) into the state; ``ids`` default to 0..n-1 and the Verlet
        history (``previous`` = (v_prev, rho_prev)) to the current values."""
        self.x.assign(np.ascontiguousarray(x, dtype=np.float32))
        self.v.assign(np.ascontiguousarray(v, dtype=np.float32))
        self.rho.assign(np.ascontiguousarray(rho, dtype=np.float32))
        n = len(x)
        self.ids.assign(np.arange(n, dtype=np.int32) if ids is None else np.ascontiguousarray(ids, dtype=np.int32))
        if self.v_prev is not None:
            vp, rp = previous if previous is not None else (v, rho)
            self.v_prev.assign(np.ascontiguousarray(vp, dtype=np.float32))
            self.rho_prev.assign(np.ascontiguousarray(rp, dtype=np.float32))
