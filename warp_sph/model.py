"""The data contract between the builder and the schemes: :class:`Model` (particles and constants of one
scene, in NumPy) and the device constants built from it once, :func:`sph_constants`.

The one definition of each physical constant lives here or in :mod:`warp_sph.kernels.constants` (which the
device code reads): ``GAMMA`` (Tait exponent), the regularisations eta^2 and the scheme option names.
"""

from dataclasses import dataclass

import numpy as np
import warp as wp

from warp_sph.kernels import constants as kc
from warp_sph.smoothing import kernel_params

GAMMA = kc.GAMMA


@dataclass
class Model:
    """Particles and constants of one scene, in NumPy, ready to upload.

    Attributes:
        x: (n, 3) float32 initial positions [m]; z = 0 in 2D. Fluid first.
        v: (n, 3) float32 initial velocities [m/s].
        rho: (n,) float32 initial densities [kg/m^3] (hydrostatic).
        n_fluid: Number of fluid particles.
        dimensions: 2 or 3.
        dp: Particle spacing [m].
        h: Smoothing length [m] (the kernel's own; see ``half_support`` for the scheme's length scale).
        support: Kernel support radius [m].
        mass: Particle mass rho0 V [kg], V the mean lattice cell the fluid starts on (dp^d when dp divides every
            fluid block; a block of n spacings s = L / n per axis has the cell prod(s)).
        rho0: Reference density [kg/m^3].
        c0: Reference speed of sound [m/s].
        b_tait: Tait stiffness rho0 c0^2 / GAMMA [Pa].
        gravity: Gravity as a 3-vector [m/s^2].
        up_axis: Index of the axis against gravity (last axis when there is no gravity).
        domain_min: Lower corner of the fluid's domain, 3-vector [m] (unused axes unbounded).
        domain_max: Upper corner [m].
        fluid_height: Highest fluid column H used for c0 [m].
        body_force: Any other constant acceleration, 3-vector [m/s^2].
        period: Domain length along each periodic axis, 0 along the others (3-vector) [m].
        c0_reason: How the sound speed was chosen (printed and written to run.json).
        geometry_log: One line per body sampled from a mesh (triangles, particles, seconds), and one per fluid
            block whose lattice cell is not the fluid's mean (its starting density), for the run's log.
        bodies: Boundary name -> its particles' id range (first, end), for force probes.
        swept: (lower, upper) corners (3,) of every place moving walls reach by time.end [m], or None.
        p_hydrostatic: (n,) float32 rho0 |g| depth [Pa] of every particle at the start, by id: a fluid particle's
            depth below its block's top, a wall particle's below the fluid above it (0 where none is); the
            hydrostatic part of ``rho`` (a velocity field's own pressure not included). DFSPH's first step starts
            its density solve from it.
        ghost: (n_boundary, 3) float32 offset [m] from each boundary particle (by id - n_fluid) to its mDBC ghost
            node, twice its distance to the wall face along the face's normal (``warp_sph.walls``); None unless
            ``solver.boundary_model`` is mdbc.
    """

    x: np.ndarray
    v: np.ndarray
    rho: np.ndarray
    n_fluid: int
    dimensions: int
    dp: float
    h: float
    support: float
    mass: float
    rho0: float
    c0: float
    b_tait: float
    gravity: np.ndarray
    up_axis: int
    domain_min: np.ndarray
    domain_max: np.ndarray
    fluid_height: float
    body_force: np.ndarray = None
    period: np.ndarray = None
    c0_reason: str = ""
    geometry_log: list = None
    bodies: dict = None
    swept: tuple = None
    p_hydrostatic: np.ndarray = None
    ghost: np.ndarray = None

    @property
    def n(self) -> int:
        return len(self.x)

    @property
    def n_boundary(self) -> int:
        return len(self.x) - self.n_fluid

    @property
    def half_support(self) -> float:
        """The schemes' length scale h of viscosity, diffusion and time step: support radius / 2 [m]."""
        return 0.5 * self.support

    def hydrostatic_density(self, depth):
        """rho(depth) = rho0 (1 + rho0 |g| depth / B)^(1/GAMMA): the Tait density of still water [kg/m^3]."""
        g = float(np.linalg.norm(self.gravity))
        return self.rho0 * (1.0 + self.rho0 * g * np.maximum(depth, 0.0) / self.b_tait) ** (1.0 / GAMMA)

    def pressure(self, rho: np.ndarray) -> np.ndarray:
        """Tait pressure [Pa] of host densities [kg/m^3] (the device's equation, in float64)."""
        s = np.asarray(rho, dtype=np.float64) / self.rho0
        return (self.b_tait * (s**GAMMA - 1.0)).astype(np.float32)


def sph_constants(model: Model, solver_cfg, viscosity: float) -> kc.SphConstants:
    """The device constants of a scene: the model's constants and the scene's ``solver`` settings.

    Args:
        model: The built scene.
        solver_cfg: The scene's ``solver`` section.
        viscosity: Kinematic viscosity nu [m^2/s] (laminar model).
    """
    c = kc.SphConstants()
    c.kernel = kernel_params(solver_cfg.kernel, model.dimensions, model.h)
    c.n_fluid = int(model.n_fluid)
    c.mass = float(model.mass)
    c.rho0 = float(model.rho0)
    c.b_tait = float(model.b_tait)
    c.c0 = float(model.c0)
    c.half_support = float(model.half_support)
    c.eta2 = float(0.01 * c.half_support * c.half_support)
    # Morris et al. (1997) regularise the laminar term with 0.01 h^2 for h = dp: relative to the kernel's h
    # (up to 2 dp here) that is 4x smaller, and the larger value measurably weakens the viscous Laplacian
    # (steady Poiseuille maximum 1.9 % high at h = 2 dp with 0.01 h^2).
    c.eta2_laminar = float(0.01 * model.dp * model.dp)
    c.delta = float(solver_cfg.density_diffusion)
    c.alpha = float(solver_cfg.artificial_viscosity)
    c.nu = float(viscosity)
    c.gravity = wp.vec3(*model.gravity.tolist())
    c.body_force = wp.vec3(*(model.body_force if model.body_force is not None else np.zeros(3)).tolist())
    c.domain_min = wp.vec3(*model.domain_min.tolist())
    c.domain_max = wp.vec3(*model.domain_max.tolist())
    c.period = wp.vec3(*(model.period if model.period is not None else np.zeros(3)).tolist())
    c.background_pressure = float(solver_cfg.background_pressure)
    c.shift = float(solver_cfg.shifting)
    c.dimensions = int(model.dimensions)
    c.own_axis, c.own_min, c.own_max = 0, -1.0e30, 1.0e30  # one rank owns everything
    return c


def scheme_options(solver_cfg) -> tuple:
    """(diffusion, viscosity, wall): the compile-time options of the rates pass (``kernels.constants``)."""
    diffusion = solver_cfg.density_diffusion_model if solver_cfg.density_diffusion > 0.0 else "none"
    return kc.DIFFUSION[diffusion], kc.VISCOSITY[solver_cfg.viscosity_model], kc.WALL[solver_cfg.boundary_model]
