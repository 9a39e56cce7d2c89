"""Particle state on a Warp device."""

import numpy as np
import warp as wp


class State:
    """Positions, velocities and densities of every particle, in the solver's (cell-sorted) order.

    Attributes:
        position: wp.array[wp.vec3], shape (n,), [m]; z = 0 in 2D.
        velocity: wp.array[wp.vec3], shape (n,), [m/s]; zero for boundary particles.
        density: wp.array[float], shape (n,), [kg/m^3].
        ids: wp.array[int], shape (n,): each particle's original index (fluid below n_fluid); None in the
            solver's half-step scratch, which shares the sorted state's ids.
        velocity_prev: wp.array[wp.vec3] or None: velocity one step earlier (Verlet scheme) [m/s].
        density_prev: wp.array[float] or None: density one step earlier (Verlet scheme) [kg/m^3].
    """

    def __init__(self, n: int, device, previous: bool = False, ids: bool = True):
        self.position = wp.zeros(n, dtype=wp.vec3, device=device)
        self.velocity = wp.zeros(n, dtype=wp.vec3, device=device)
        self.density = wp.zeros(n, dtype=float, device=device)
        self.ids = wp.zeros(n, dtype=int, device=device) if ids else None
        self.velocity_prev = wp.zeros(n, dtype=wp.vec3, device=device) if previous else None
        self.density_prev = wp.zeros(n, dtype=float, device=device) if previous else None

    def arrays(self) -> dict:
        """The state's arrays by name (the ``*_prev`` ones only when present)."""
        out = {"position": self.position, "velocity": self.velocity, "density": self.density}
        if self.ids is not None:
            out["ids"] = self.ids
        if self.velocity_prev is not None:
            out.update(velocity_prev=self.velocity_prev, density_prev=self.density_prev)
        return out

    @property
    def nbytes(self) -> int:
        """Device memory of the state's arrays [bytes]."""
        return sum(wp.types.type_size_in_bytes(a.dtype) * a.size for a in self.arrays().values())

    def upload(self, position: np.ndarray, velocity: np.ndarray, density: np.ndarray, ids=None, previous=None):
        """Copies host arrays (n, 3), (n, 3), (n,) into the state; ``ids`` default to 0..n-1 and the Verlet
        history (``previous`` = (velocity_prev, density_prev)) to the current values."""
        self.position.assign(np.ascontiguousarray(position, dtype=np.float32))
        self.velocity.assign(np.ascontiguousarray(velocity, dtype=np.float32))
        self.density.assign(np.ascontiguousarray(density, dtype=np.float32))
        n = len(position)
        self.ids.assign(np.arange(n, dtype=np.int32) if ids is None else np.ascontiguousarray(ids, dtype=np.int32))
        if self.velocity_prev is not None:
            vp, rp = previous if previous is not None else (velocity, density)
            self.velocity_prev.assign(np.ascontiguousarray(vp, dtype=np.float32))
            self.density_prev.assign(np.ascontiguousarray(rp, dtype=np.float32))
