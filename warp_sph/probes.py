"""Probes: quantities measured from the particles during a run and streamed to ``probes.csv``.

Every probe is evaluated on the device where the particles are (``kernels.probes``; force probes through the
scheme's wall forces): a sample copies a few sums to the host, never the particles. Each probe is one column (time
first):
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
                    1/2 crossing interpolated linearly between the samples either side (``mode: column``);
                    or, with ``mode: wetted``, the floor's height plus the wet length of the whole line,
                    integral of [f >= 1/2] dy with f linear between samples: what a resistance wire gauge
                    reads, water in the air above the column included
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
import warp as wp

from warp_sph.kernels import probes as kp
from warp_sph.smoothing import kernel_params
from warp_sph.state import State

# What a sample reads of the device's sums (``kernels.probes``): their fixed points.
_FRACTION = 1.0 / float(2.0**40)
_PRESSURE = 1.0 / float(2.0**20)


class Probes:
    """The scene's probes, evaluated on a simulation's particles.

    Every probe but the force probes is evaluated on the device (``kernels.probes.sample_probes``: one pass over
    the fluid particles adds each to the sample points it reaches, in fixed-point sums), so a sample copies a few
    sums to the host, not the particles. A decomposed run gathers its fluid on rank 0 and evaluates it there the
    same way, so it writes what one rank would.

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
        self._wants_particles = any(p.type != "force_component" for p in self.specs)
        self._wants_pressure = any(p.type == "pressure" for p in self.specs)
        self._wants_energy = any(p.type == "kinetic_energy" for p in self.specs)
        if self._wants_particles:
            self._build_tables()

    def __len__(self):
        return len(self.specs)

    def header(self) -> str:
        return ",".join(["time"] + self.names)

    # --- the sample points, built once ---------------------------------------------------------------
    def _build_tables(self):
        sim, m = self.sim, self.sim.model
        up = m.up_axis
        floor = float(m.domain_min[up])
        self._ds = 0.25 * m.dp  # a height line's samples: dp/4 apart (2.5 % of a wave 10 dp high)
        # Samples from the floor to one support above the domain's top, which holds every fluid particle.
        count = int(math.floor((float(m.domain_max[up]) + m.support - floor) / self._ds)) + 1
        feet, self._lines = [], {}
        for k, p in enumerate(self.specs):
            if p.type == "height":
                foot = np.zeros(3)
                foot[: m.dimensions] = np.asarray(p.position, dtype=np.float64)[: m.dimensions]
                foot[up] = floor
                self._lines[k] = (len(feet) * count, count)
                feet.append(foot)
        self._line_ys = floor + self._ds * np.arange(count)
        point_row = len(feet) * count
        centres, reaches, firsts, sizes, points, self._groups = [], [], [], [], [], {}
        for k, p in enumerate(self.specs):
            if p.type == "pressure":
                read, hydro = self._read_points(p)
                centre = read.mean(axis=0)
                self._groups[k] = (point_row + len(points), len(read), hydro)
                centres.append(centre)
                reaches.append(float(np.linalg.norm(read - centre[None, :], axis=1).max()) + m.support)
                firsts.append(len(points))
                sizes.append(len(read))
                points.extend(read)
        dev = sim.device

        def vec3s(rows):
            return wp.array(np.asarray(rows, dtype=np.float32).reshape(-1, 3), dtype=wp.vec3, device=dev)

        def ints(values):
            return wp.array(np.asarray(values, dtype=np.int32), dtype=int, device=dev)

        t = kp.ProbeTables()
        t.kernel = kernel_params(sim.scene.solver.kernel, m.dimensions, m.h)
        t.mass = float(m.mass)
        t.n_fluid = int(sim.n_fluid)
        t.up = int(up)
        t.ds = float(self._ds)
        t.line_foot = vec3s(feet)
        t.line_first = ints([self._lines[k][0] for k in sorted(self._lines)])
        t.line_count = ints([count] * len(feet))
        t.group_centre = vec3s(centres)
        t.group_reach = wp.array(np.asarray(reaches, dtype=np.float32), dtype=float, device=dev)
        t.group_first = ints(firsts)
        t.group_count = ints(sizes)
        t.points = vec3s(points)
        t.point_row = int(point_row)
        t.energy = int(self._wants_energy)
        self._tables = t
        s = kp.ProbeSums()
        s.sums = wp.zeros((max(point_row + len(points), 1), 2), dtype=wp.int64, device=dev)
        s.front = wp.zeros(3, dtype=float, device=dev)
        s.speed2 = wp.zeros(1, dtype=wp.float64, device=dev)
        s.count = wp.zeros(1, dtype=int, device=dev)
        s.v2 = wp.zeros(1, dtype=wp.float64, device=dev)
        self._sums = s
        self._no_pressure = wp.zeros(1, dtype=float, device=dev)  # read by no point when no pressure probe

    def _read_points(self, p):
        """``(points (k, 3), hydro (k,))``: where pressure probe ``p`` reads [m] and what each reading adds to
        carry it back to the face [Pa] (see the module docstring)."""
        m = self.sim.model
        d = m.dimensions
        point = np.zeros(3)
        point[:d] = np.asarray(p.point, dtype=np.float64)[:d]
        normal = getattr(p, "normal", None)
        if normal is None or not np.any(normal):  # no normal (the zero vector): a point probe
            return point[None, :], np.zeros(1)
        n = np.zeros(3)
        n[:d] = np.asarray(normal, dtype=np.float64)[:d]
        n /= np.linalg.norm(n)
        g = np.zeros(3)
        g[:d] = m.gravity[:d]
        diameter = float(getattr(p, "diameter", 0.0) or 0.0)
        faces = [np.pad(f, (0, 3 - d)) for f in self._face_points(point[:d], n[:d], diameter)]
        read = np.array([f + m.half_support * n for f in faces])
        hydro = np.array([m.rho0 * float(np.dot(g, f - r)) for f, r in zip(faces, read, strict=True)])
        return read, hydro

    # --- one sample ----------------------------------------------------------------------------------
    def _particles(self):
        """``(state, n)`` to evaluate: the simulation's own state on one process; on rank 0 of a decomposed run
        its gathered fluid uploaded to this rank's device (None on the other ranks, which only help gather)."""
        sim = self.sim
        if not sim.is_decomposed:
            return sim.state, sim.scheme.n_active
        f = sim.fluid()
        if f is None:
            return None
        d = sim.model.dimensions
        n = len(f["density"])
        x, v = np.zeros((n, 3), np.float32), np.zeros((n, 3), np.float32)
        x[:, :d], v[:, :d] = f["position"], f["velocity"]
        state = State(max(n, 1), sim.device)
        if n:
            state.upload(x, v, f["density"])
        return state, n

    def _evaluate(self):
        """The device's sums for this sample as host values: ``(sums (rows, 2) float64, totals dict)``, or None on
        a rank other than 0 of a decomposed run."""
        got = self._particles()
        if got is None:
            return None
        state, n = got
        s = self._sums
        if self._wants_energy and s.v2.shape[0] < n:
            s.v2 = wp.zeros(n, dtype=wp.float64, device=self.sim.device)
        s.sums.zero_()
        s.front.fill_(-math.inf)
        s.speed2.zero_()
        s.count.zero_()
        p = self.sim.scheme.pressure_array(state, n) if self._wants_pressure and n else self._no_pressure
        if n:
            wp.launch(
                kp.sample_probes,
                n,
                inputs=[self._tables, state.x, state.v, state.rho, p, state.ids],
                outputs=[s],
                device=self.sim.device,
            )
        raw = s.sums.numpy()
        sums = np.empty(raw.shape)
        sums[:, 0] = raw[:, 0] * _FRACTION
        sums[:, 1] = raw[:, 1] * _PRESSURE
        totals = {
            "count": int(s.count.numpy()[0]),
            "front": s.front.numpy().astype(np.float64),
            "speed2": float(s.speed2.numpy()[0]),
            "v2": float(wp.utils.array_sum(s.v2, value_count=n)) if n and self._wants_energy else 0.0,
        }
        return sums, totals

    def sample(self) -> list:
        """Current values of every probe (NaN where a pressure probe is dry); None on a rank other than 0 of a
        decomposed run, which only takes part in gathering."""
        sim = self.sim
        if self._wants_forces and (self._wall_forces is None or self._wall_forces[0] != sim.steps):
            self._wall_forces = (sim.steps, *sim.wall_forces())
        sums, totals = None, None
        if self._wants_particles:
            got = self._evaluate()
            if got is None:
                return None
            sums, totals = got
        elif not sim.is_root:
            return None
        m = sim.model
        out = []
        forces = {}
        for k, p in enumerate(self.specs):
            if p.type == "force_component":
                key = id(p.force)
                if key not in forces:
                    forces[key] = self._force(p.force)
                out.append(forces[key][p.component])
            elif p.type == "front":
                out.append(float(totals["front"]["xyz".index(p.axis)]))
            elif p.type == "pressure":
                out.append(self._pressure(k, sums))
            elif p.type == "height":
                out.append(self._height(k, sums))
            elif p.type == "kinetic_energy":
                out.append(float(0.5 * m.mass * totals["v2"]))
            elif p.type == "mass":
                out.append(float(m.mass * totals["count"]))
            else:
                out.append(math.sqrt(totals["speed2"]) if totals["count"] else 0.0)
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

    def _pressure(self, k, sums):
        """Pressure probe ``k`` from its read points' sums: Shepard's interpolation at each, carried back to the
        face, averaged (see the module docstring); NaN where a read point has no fluid within the support."""
        row, count, hydro = self._groups[k]
        weight, weighted = sums[row : row + count, 0], sums[row : row + count, 1]
        if np.any(weight <= 0.0):
            return math.nan
        return float(np.mean(weighted / weight + hydro))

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

    def _height(self, k, sums):
        """Height probe ``k`` from its line's volume fractions (see the module docstring)."""
        m = self.sim.model
        floor = float(self._line_ys[0])
        first, count = self._lines[k]
        fraction, ys = sums[first : first + count, 0], self._line_ys
        if self.specs[k].mode == "wetted":
            return floor + wet_length(fraction, self._ds)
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


def wet_length(fraction: np.ndarray, ds: float) -> float:
    """The length [m] of a line sampled every ``ds`` [m] along which the volume fraction, linear between samples,
    is at least 1/2."""
    f0, f1 = fraction[:-1] - 0.5, fraction[1:] - 0.5
    both = (f0 >= 0.0) & (f1 >= 0.0)
    cross = (f0 >= 0.0) != (f1 >= 0.0)
    # Where a segment crosses 1/2, its wet part runs from the wet end to the crossing.
    wet_end = np.where(f0 >= 0.0, f0, f1)
    part = np.abs(wet_end[cross]) / np.abs(f0[cross] - f1[cross])
    return float(ds * (np.count_nonzero(both) + part.sum()))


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


def before_or_at(t: float, time: float) -> bool:
    """Whether a sample at ``t`` [s] was taken by the time ``time`` [s] (to the CSV's nine digits)."""
    return t <= time + 1e-9 * max(1.0, abs(time))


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
        if mode == "a":  # drop the samples of the run beyond the checkpoint: they are taken again
            lines = self.path.read_text(encoding="utf-8").splitlines(keepends=True)
            kept = lines[:1] + [ln for ln in lines[1:] if before_or_at(float(ln.split(",", 1)[0]), sim.time)]
            self.path.write_text("".join(kept), encoding="utf-8")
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
