"""The WCSPH solver: one symplectic step as the pipeline neighbours -> density -> EOS/forces -> integrate.

All scratch memory is allocated in the constructor; :meth:`Solver.step` only launches kernels, so it can be
captured in a CUDA graph for a fixed ``dt``.
"""

import math

import numpy as np
import warp as wp

from warp_sph.builder import Model
from warp_sph.kernels import wcsph as kw
from warp_sph.smoothing import kernel_params
from warp_sph.state import State

_DIFFUSION = {"none": kw.DIFFUSION_NONE, "molteni": kw.DIFFUSION_MOLTENI, "fourtakas": kw.DIFFUSION_FOURTAKAS}
_VISCOSITY = {"artificial": kw.VISCOSITY_ARTIFICIAL, "laminar": kw.VISCOSITY_LAMINAR}


def make_params(model: Model, solver_cfg, viscosity: float) -> kw.SphParams:
    """Packs the model's constants and the scene's solver settings into the device struct."""
    p = kw.SphParams()
    p.kernel = kernel_params(solver_cfg.kernel, model.dimensions, model.h)
    p.n_fluid = int(model.n_fluid)
    p.mass = float(model.mass)
    p.rho0 = float(model.rho0)
    p.b_tait = float(model.b_tait)
    p.c0 = float(model.c0)
    p.h = float(0.5 * model.support)
    p.eta2 = float(0.01 * p.h * p.h)
    delta = solver_cfg.density_diffusion
    model_name = solver_cfg.density_diffusion_model if delta > 0.0 else "none"
    p.delta = float(delta)
    p.diffusion = int(_DIFFUSION[model_name])
    p.alpha = float(solver_cfg.artificial_viscosity)
    p.nu = float(viscosity)
    p.viscosity = int(_VISCOSITY[solver_cfg.viscosity_model])
    p.gravity = wp.vec3(*model.gravity.tolist())
    p.domain_min = wp.vec3(*model.domain_min.tolist())
    p.domain_max = wp.vec3(*model.domain_max.tolist())
    return p


class Solver:
    """Weakly-compressible SPH with dynamic boundary particles and symplectic time integration.

    Args:
        model: Particles and constants from :func:`warp_sph.builder.build`.
        solver_cfg: The scene's ``solver`` section.
        viscosity: Kinematic viscosity nu [m^2/s] (used by the laminar model and its time-step limit).
        device: Warp device.
    """

    def __init__(self, model: Model, solver_cfg, viscosity: float, device):
        self.device = wp.get_device(device)
        self.model = model
        self.params = make_params(model, solver_cfg, viscosity)
        self.cfl = float(solver_cfg.cfl)
        self.summation = solver_cfg.density_model == "summation"
        self.viscous_dt = (
            0.125 * self.params.h**2 / viscosity
            if solver_cfg.viscosity_model == "laminar" and viscosity > 0.0
            else math.inf
        )
        n = len(model.positions)
        self.n = n
        self.n_fluid = model.n_fluid
        # Hash table resolution: about one cell per particle, capped; the grid stores only an index list.
        cells = max(16, min(256, int(round(n ** (1.0 / model.dimensions)))))
        depth = 1 if model.dimensions == 2 else cells
        self.grid = wp.HashGrid(cells, cells, depth, device=self.device)
        self._mid = State(n, self.device)
        self._dvdt = wp.zeros(n, dtype=wp.vec3, device=self.device)
        self._drhodt = wp.zeros(n, dtype=float, device=self.device)
        self._dt_bound = wp.full(1, 1.0e30, dtype=float, device=self.device)
        self._check_count = wp.zeros(2, dtype=int, device=self.device)
        self._check_first = wp.zeros(2, dtype=int, device=self.device)

    # --- pipeline stages -------------------------------------------------------------------------------
    def _neighbours(self, state: State):
        self.grid.build(state.position, self.params.kernel.support)

    def _density(self, state: State):
        wp.launch(
            kw.sum_density,
            self.n,
            inputs=[self.grid.id, self.params, state.position, self.params.rho0],
            outputs=[state.density],
            device=self.device,
        )

    def _rates(self, state: State):
        wp.launch(
            kw.compute_rates,
            self.n,
            inputs=[self.grid.id, self.params, state.position, state.velocity, state.density],
            outputs=[self._dvdt, self._drhodt, self._dt_bound],
            device=self.device,
        )

    def _evaluate(self, state: State, refresh_density: bool):
        self._neighbours(state)
        if self.summation and refresh_density:
            self._density(state)
        self._rates(state)

    def step(self, state_in: State, state_out: State, dt: float):
        """Advances ``state_in`` by ``dt`` [s] into ``state_out`` (symplectic predictor-corrector).

        ``state_in`` is not modified. Also records the stable time step for :meth:`stable_dt`.
        """
        self._dt_bound.fill_(1.0e30)
        # Rates at t (in summation mode state_in's density is already the summation at its positions).
        self._evaluate(state_in, refresh_density=False)
        wp.launch(
            kw.predict_half_step,
            self.n,
            inputs=[
                self.params,
                state_in.position,
                state_in.velocity,
                state_in.density,
                self._dvdt,
                self._drhodt,
                0.5 * dt,
            ],
            outputs=[self._mid.position, self._mid.velocity, self._mid.density],
            device=self.device,
        )
        # Rates at t + dt/2.
        self._evaluate(self._mid, refresh_density=True)
        wp.launch(
            kw.correct_full_step,
            self.n,
            inputs=[
                self.params,
                state_in.position,
                state_in.velocity,
                state_in.density,
                self._mid.density,
                self._dvdt,
                self._drhodt,
                dt,
            ],
            outputs=[state_out.position, state_out.velocity, state_out.density],
            device=self.device,
        )
        if self.summation:
            self._neighbours(state_out)
            self._density(state_out)

    def prepare(self, state: State):
        """Makes a freshly uploaded state consistent (summation density) and records its stable time step."""
        self._dt_bound.fill_(1.0e30)
        self._evaluate(state, refresh_density=True)

    def stable_dt(self) -> float:
        """The largest stable time step [s] from the last evaluated rates (CFL, force and viscous limits)."""
        bound = float(self._dt_bound.numpy()[0])
        return min(self.cfl * bound, self.viscous_dt)

    def check(self, state: State):
        """Counts fluid particles that are non-finite or outside the domain.

        Returns:
            ``(nonfinite, first_nonfinite, outside, first_outside)``; a ``first_*`` of -1 means none.
        """
        self._check_count.zero_()
        self._check_first.fill_(self.n_fluid)
        wp.launch(
            kw.check_fluid,
            self.n_fluid,
            inputs=[self.params, state.position, state.velocity, state.density],
            outputs=[self._check_count, self._check_first],
            device=self.device,
        )
        c = self._check_count.numpy()
        f = self._check_first.numpy()
        first = [int(x) if x < self.n_fluid else -1 for x in f]
        return int(c[kw.CHECK_NONFINITE]), first[0], int(c[kw.CHECK_OUTSIDE]), first[1]

    def pressure(self, density: np.ndarray) -> np.ndarray:
        """Tait pressure [Pa] of host densities [kg/m^3] (the same equation as the device)."""
        s = density.astype(np.float64) / self.model.rho0
        return (self.model.b_tait * (s**7 - 1.0)).astype(np.float32)
