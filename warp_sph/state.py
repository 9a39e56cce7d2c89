"""Particle state on a Warp device."""

import numpy as np
import warp as wp


class State:
    """Positions, velocities and densities of every particle (fluid first, then boundary).

    Attributes:
        position: wp.array[wp.vec3], shape (n,), [m]; z = 0 in 2D.
        velocity: wp.array[wp.vec3], shape (n,), [m/s]; zero for boundary particles.
        density: wp.array[float], shape (n,), [kg/m^3].
    """

    def __init__(self, n: int, device):
        self.position = wp.zeros(n, dtype=wp.vec3, device=device)
        self.velocity = wp.zeros(n, dtype=wp.vec3, device=device)
        self.density = wp.zeros(n, dtype=float, device=device)

    @property
    def count(self) -> int:
        return self.position.shape[0]

    def assign(self, other: "State"):
        """Copies ``other`` into this state (same size and device)."""
        wp.copy(self.position, other.position)
        wp.copy(self.velocity, other.velocity)
        wp.copy(self.density, other.density)

    def upload(self, position: np.ndarray, velocity: np.ndarray, density: np.ndarray):
        """Copies host arrays (n, 3), (n, 3), (n,) into the state."""
        self.position.assign(np.ascontiguousarray(position, dtype=np.float32))
        self.velocity.assign(np.ascontiguousarray(velocity, dtype=np.float32))
        self.density.assign(np.ascontiguousarray(density, dtype=np.float32))
