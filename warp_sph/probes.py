"""Probes: quantities measured from the particles during a run and streamed to ``probes.csv``.

Each probe is one column (time first):
    front           largest fluid coordinate along an axis [m]
    pressure        pressure at a point, Shepard-interpolated from fluid particles:
                    p(x) = sum_j V_j p_j W(x - x_j) / sum_j V_j W(x - x_j), V_j = m / rho_j [Pa]
                    (empty where no fluid particle is within the kernel support). With ``normal`` (the wall's
                    outward normal, into the fluid) it is a wall sensor: the point is on the wall face and
                    the pressure is read at ``half_support`` (h, about 1.3 dp) off the wall along the normal,
                    where at least half of the kernel support lies in the fluid (on the face itself the wall
                    particles, which carry no fluid pressure, would fill half of it), then carried back to
                    the face with the hydrostatic term p_face = p + rho0 g . (x_face - x); with ``diameter``
                    it is averaged over the sensor's face (a disc in 3D, a segment in 2D), as a transducer
                    integrates over its membrane. ``filter`` smooths the written column (the raw value
                    goes to NAME_raw): ``moving_average`` over the last ``window`` seconds, or ``lowpass``,
                    a first-order filter with time constant ``window``.
    height          free-surface height at a horizontal position: the top of the water column standing on
                    the floor there, i.e. the highest point of the run of the vertical line, starting at
                    most one kernel support above the floor and broken by no dry gap longer than one
                    support, where the fluid volume fraction sum_j V_j W(x - x_j) is at least 1/2 [m] (a
                    splash above the column is not the surface); sampled every dp/4 along the line, the
                    1/2 crossing interpolated linearly between the samples either side
    force           the force and moment the fluid exerts on a named boundary ``body``: the sum over its
                    particles b of the rates pass's fluid-wall pair forces seen from the wall,
                    F = sum_b sum_f m^2 (p_f/rho_f^2 + p_b/rho_b^2 + Pi_fb) grad_f W_fb [N], and
                    M = sum_b (x_b - about) x F_b [N m] (per metre of depth in 2D); one column per component,
                    NAME_Fx, NAME_Fy[, NAME_Fz], NAME_Mz (2D) or NAME_Mx, NAME_My, NAME_Mz (3D)
    kinetic_energy  sum_j m v_j^2 / 2 [J] (per metre of depth in 2D)
    mass            sum_j m [kg]
    max_velocity    max_j |v_j| [m/s]
"""

import math
from collections import deque
from types import SimpleNamespace

import numpy as np

from warp_sph.smoothing import kernel_params, kernel_values


def _kernel_values(sim, r):
    """W(r, h) [1/m^d] of the simulation's kernel at distances ``r`` [m], by the device functions."""
    m = sim.model
    return kernel_values(kernel_params(sim.scene.solver.kernel, m.dimensions, m.h), r, sim.device)


class Probes:
    """The scene's probes, evaluated on a simulation's particles.

    Args:
        sim: The :class:`~warp_sph.simulation.Simulation` (for the scene, kernel and particle mass).
    """

    def __init__(self, sim):
        self.sim = sim
        self.specs = []
        counts = {}
        self.names = []
        d = sim.model.dimensions
        components = ["Fx", "Fy"] + (["Fz", "Mx", "My", "Mz"] if d == 3 else ["Mz"])
        for p in sim.scene.probes:
            if p.type == "force":  # one column per component, each its own entry
                for c in components:
                    self.specs.append(SimpleNamespace(type="force_component", force=p, component=c))
                    self.names.append(f"{p.name or p.body}_{c}")
                continue
            self.specs.append(p)
            k = counts.get(p.type, 0)
            counts[p.type] = k + 1
            default = (
                f"front_{p.axis}"
                if p.type == "front"
                else (f"{p.type}_{k}" if p.type in ("pressure", "height") else p.type)
            )
            self.names.append(p.name or default)
        self._wall_forces = None  # (step, forces, positions) of every boundary particle at the last sample
        self._wants_forces = any(p.type == "force_component" for p in self.specs)

    def __len__(self):
        return len(self.specs)

    def header(self) -> str:
        return ",".join(["time"] + self.names)

    def sample(self) -> list:
        """Current values of every probe (NaN where a pressure probe is dry); None on a rank other than 0 of a
        decomposed run, which only takes part in gathering the particles."""
        sim = self.sim
        f = sim.fluid()
        if self._wants_forces and (self._wall_forces is None or self._wall_forces[0] != sim.steps):
            self._wall_forces = (sim.steps, *sim.wall_forces())
        if f is None:
            return None
        m = sim.model
        x = f["position"].astype(np.float64)
        v = f["velocity"].astype(np.float64)
        rho = f["density"].astype(np.float64)
        out = []
        forces = {}
        for p in self.specs:
            if p.type == "force_component":
                key = id(p.force)
                if key not in forces:
                    forces[key] = self._force(p.force)
                out.append(forces[key][p.component])
            elif p.type == "front":
                out.append(float(x[:, "xyz".index(p.axis)].max()))
            elif p.type == "pressure":
                out.append(self._pressure(p, x, rho, f["pressure"].astype(np.float64)))
            elif p.type == "height":
                out.append(self._height(np.array(p.position), x, rho))
            elif p.type == "kinetic_energy":
                out.append(float(0.5 * m.mass * np.sum(v * v)))
            elif p.type == "mass":
                out.append(float(m.mass * len(x)))
            else:
                out.append(float(np.sqrt(np.max(np.sum(v * v, axis=1)))) if len(v) else 0.0)
        return out

    def _force(self, p) -> dict:
        """Force and moment components on body ``p.body`` (see the module docstring)."""
        sim = self.sim
        first, end = sim.model.bodies[p.body]
        n_f = sim.n_fluid
        f = self._wall_forces[1][first - n_f : end - n_f]
        x = self._wall_forces[2][first - n_f : end - n_f].astype(np.float64)  # where they are now (moving walls)
        about = np.zeros(3)
        about[: sim.model.dimensions] = p.about
        total = f.sum(axis=0)
        moment = np.cross(x - about, f).sum(axis=0)
        return {
            "Fx": float(total[0]),
            "Fy": float(total[1]),
            "Fz": float(total[2]),
            "Mx": float(moment[0]),
            "My": float(moment[1]),
            "Mz": float(moment[2]),
        }

    def _weights(self, point, x):
        m = self.sim.model
        r = np.linalg.norm(x - point[None, :], axis=1)
        near = r < m.support
        return near, _kernel_values(self.sim, r[near])

    def _pressure(self, p, x, rho, pressure):
        """Pressure probe ``p``: a point, or a wall sensor (normal, diameter), see the module docstring."""
        point = np.array(p.point, dtype=np.float64)
        normal = getattr(p, "normal", None)
        if normal is None or not np.any(normal):  # no normal (the zero vector): a point probe
            return self._interpolate(point, x, rho, pressure)
        m = self.sim.model
        n = np.array(normal, dtype=np.float64)
        n /= np.linalg.norm(n)
        offset = m.half_support
        g = m.gravity[: m.dimensions]
        diameter = float(getattr(p, "diameter", 0.0) or 0.0)
        # The particles any of the face's read points can reach, found once: each point then searches only
        # them (the same particles and order as a search of all, so the same sums).
        reach = 0.5 * diameter + offset + m.support
        near = np.linalg.norm(x - point[None, :], axis=1) < reach
        x, rho, pressure = x[near], rho[near], pressure[near]
        values = []
        for face in self._face_points(point, n, diameter):
            probe = face + offset * n
            value = self._interpolate(probe, x, rho, pressure)
            values.append(value + m.rho0 * float(np.dot(g, face - probe)))
        values = np.array(values)
        return float(np.mean(values)) if np.all(np.isfinite(values)) else math.nan

    def _face_points(self, centre, normal, diameter):
        """Points covering a sensor face of ``diameter`` centred on ``centre`` (area-weighted: a square lattice
        of spacing dp/4 cut to the disc in 3D, to the segment in 2D); the centre alone for a point sensor."""
        m = self.sim.model
        radius = 0.5 * diameter
        if radius <= 0.0:
            return [centre]
        d = m.dimensions
        # Two (3D) or one (2D) unit vectors spanning the face.
        helper = np.eye(d)[int(np.argmin(np.abs(normal)))]
        t1 = helper - np.dot(helper, normal) * normal
        t1 /= np.linalg.norm(t1)
        step = 0.25 * m.dp
        k = int(np.ceil(radius / step))
        ticks = step * np.arange(-k, k + 1)
        if d == 2:
            return [centre + a * t1 for a in ticks if abs(a) <= radius + 1e-12]
        t2 = np.cross(normal, t1)
        return [centre + a * t1 + b * t2 for a in ticks for b in ticks if a * a + b * b <= radius * radius + 1e-12]

    def _interpolate(self, point, x, rho, pressure):
        near, w = self._weights(point, x)
        vol = self.sim.model.mass / rho[near]
        s = np.sum(vol * w)
        return float(np.sum(vol * w * pressure[near]) / s) if s > 0 else math.nan

    def _height(self, position, x, rho):
        m = self.sim.model
        up = m.up_axis
        floor = float(m.domain_min[up])
        horizontal = [a for a in range(m.dimensions) if a != up]
        column = np.all([np.abs(x[:, a] - position[a]) < m.support for a in horizontal], axis=0)
        if not np.any(column):
            return floor
        xc, vol = x[column], m.mass / rho[column]
        top = xc[:, up].max() + m.support
        ys = np.arange(floor, top, 0.25 * m.dp)
        pts = np.repeat(position[None, : m.dimensions].astype(np.float64), len(ys), axis=0)
        pts[:, up] = ys
        r = np.linalg.norm(pts[:, None, :] - xc[None, :, :], axis=2)
        w = _kernel_values(self.sim, r).reshape(r.shape)
        fraction = w @ vol
        wet = np.flatnonzero(fraction >= 0.5)
        # The column standing on the floor: its first wet point lies within one support of the floor (the
        # fraction is 1/2 at a wall face, less below it), and it goes on across dry gaps shorter than one
        # support (voids between particle layers, the thinning beside a wall); a wet run beyond a longer gap
        # is water in the air (a splash), not the column.
        if len(wet) == 0 or ys[wet[0]] > floor + m.support:
            return floor
        gaps = np.flatnonzero(np.diff(ys[wet]) > m.support)
        last = wet[gaps[0]] if len(gaps) else wet[-1]
        if last + 1 >= len(ys):
            return float(ys[last])
        # The surface between the last wet sample and the dry one above it, where the fraction crosses 1/2
        # (linear between the two: the samples are dp/4 apart, a step of 2.5 % of a wave 10 dp high).
        f0, f1 = fraction[last], fraction[last + 1]
        return float(ys[last] + (ys[last + 1] - ys[last]) * (f0 - 0.5) / (f0 - f1))


class _Filter:
    """A causal filter of one probe column: ``moving_average`` over ``window`` s or first-order ``lowpass``
    with time constant ``window`` s."""

    def __init__(self, kind: str, window: float):
        self.kind, self.window = kind, float(window)
        self.samples = deque()
        self.state = None
        self.last_t = None

    def __call__(self, t: float, value: float) -> float:
        if not math.isfinite(value):
            return value
        if self.kind == "moving_average":
            self.samples.append((t, value))
            while self.samples and self.samples[0][0] < t - self.window - 1e-12:
                self.samples.popleft()
            return float(np.mean([v for _, v in self.samples]))
        if self.state is None:
            self.state = value
        else:
            a = 1.0 - math.exp(-(t - self.last_t) / self.window)
            self.state += a * (value - self.state)
        self.last_t = t
        return float(self.state)


class ProbeWriter:
    """Streams probe samples to ``DIR/probes.csv`` (one line per sample, flushed). A probe with a ``filter``
    writes its filtered value under its name and the raw one under ``NAME_raw``."""

    def __init__(self, sim, directory, resume: bool = False):
        import pathlib

        self.probes = Probes(sim)
        self.path = pathlib.Path(directory) / "probes.csv"
        self.filters = {}
        names = []
        for k, (spec, name) in enumerate(zip(self.probes.specs, self.probes.names, strict=True)):
            names.append(name)
            flt = getattr(spec, "filter", None)
            if flt is not None:
                self.filters[k] = _Filter(flt.type, flt.window)
                names.append(f"{name}_raw")
        self.header = ",".join(["time"] + names)
        self._file = None
        if not sim.is_root:
            return  # only rank 0 of a decomposed run writes
        mode = "a" if resume and self.path.exists() else "w"
        self._file = open(self.path, mode, encoding="utf-8")  # noqa: SIM115 - kept open for the whole run
        if mode == "w":
            self._file.write(self.header + "\n")
        self._file.flush()

    def __call__(self, sim):
        values = []
        sample = self.probes.sample()
        if sample is None:
            return
        for k, v in enumerate(sample):
            if k in self.filters:
                values += [self.filters[k](sim.time, v), v]
            else:
                values.append(v)
        self._file.write(",".join([f"{sim.time:.9g}"] + ["" if v != v else f"{v:.9g}" for v in values]) + "\n")
        self._file.flush()

    def close(self):
        if self._file is not None:
            self._file.close()
