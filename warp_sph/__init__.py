"""warp_sph: weakly-compressible SPH fluids in NVIDIA Warp.

Public API: :func:`load_scene`, :class:`Simulation`, :class:`OutputWriter`, :class:`SceneError`,
:class:`SimulationError`.
"""

from warp_sph.io.output import OutputWriter
from warp_sph.scene import Scene, SceneError, load_scene
from warp_sph.simulation import Simulation, SimulationError

__all__ = ["OutputWriter", "Scene", "SceneError", "Simulation", "SimulationError", "load_scene"]
