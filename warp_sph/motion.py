"""Walls that move: the rigid motions of ``boundaries[K].motion`` (translate, sinusoid, rotate, table), evaluated
on the host for each body and applied to its particles on the device (:mod:`warp_sph.kernels.motion`).

A body's particles are placed from their initial positions at every step, x = c + R(t) (x0 - c) + d(t), so
the motion's phase is a function of the simulated time alone: a resumed run continues it exactly.
"""

import math
import pathlib

import numpy as np

from warp_sph.errors import SceneError


def read_table(sec, key: str, scene) -> np.ndarray:
    """The (m, 1 + d) table of a ``table`` motion: time [s], then the displacement per axis [m]."""
    path = pathlib.Path(sec.file)
    if not path.is_absolute():
        path = pathlib.Path(scene.base_dir) / path
    if not sec.file or not path.is_file():
        raise SceneError(f"{key}.file", f"{path}: no such file (a table motion needs its CSV)", scene.source)
    try:
        rows = [line for line in path.read_text().splitlines() if line.strip() and not line.lstrip().startswith("#")]
        if rows and not rows[0].split(",")[0].strip().replace(".", "", 1).replace("-", "", 1).isdigit():
            rows = rows[1:]  # a header line
        table = np.array([[float(v) for v in r.split(",")] for r in rows], dtype=np.float64)
    except ValueError as err:
        raise SceneError(f"{key}.file", f"{path}: not a table of numbers ({err})", scene.source) from None
    d = scene.dimensions
    if table.ndim != 2 or table.shape[1] != 1 + d or len(table) < 2:
        raise SceneError(
            f"{key}.file", f"{path}: needs at least 2 rows of time and {d} displacement components", scene.source
        )
    if np.any(np.diff(table[:, 0]) <= 0):
        raise SceneError(f"{key}.file", f"{path}: times must increase", scene.source)
    return table


def check(scene) -> None:
    """Each motion's own keys: a direction, a speed or a table; refuses what cannot move anything."""
    for i, b in enumerate(scene.boundaries):
        m, key = b.motion, f"boundaries[{i}].motion"
        if m is None:
            continue
        if m.type == "translate" and not any(m.velocity):
            scene_error(scene, f"{key}.velocity", "a translate motion needs a non-zero velocity")
        if m.type == "sinusoid" and (not any(m.axis) or m.amplitude <= 0.0):
            scene_error(scene, f"{key}.axis", "a sinusoid motion needs a non-zero axis and amplitude > 0")
        if m.type == "rotate":
            if m.angular_velocity == 0.0:
                scene_error(scene, f"{key}.angular_velocity", "a rotate motion needs a non-zero angular velocity")
            if scene.dimensions == 3 and not any(m.axis):
                scene_error(scene, f"{key}.axis", "a rotate motion in 3D needs its axis")
        if m.type == "table":
            read_table(m, key, scene)


def scene_error(scene, path, problem):
    raise SceneError(path, problem, scene.source)


def _axis_rotation(axis, angle) -> np.ndarray:
    """Rodrigues' rotation matrix about unit ``axis`` by ``angle`` [rad]."""
    k = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * kx @ kx


class BodyMotion:
    """One body's motion: :meth:`at` gives (R, d, v, omega, centre) at time t (3-vectors, a 3x3 matrix), on the
    host, for the swept bounds the cell grid must cover; the steps place the bodies on the device
    (``kernels.motion.place_bodies``, tested against :meth:`at`)."""

    def __init__(self, sec, key, scene):
        d = scene.dimensions
        self.sec = sec
        self.start = float(sec.start)
        pad = np.zeros(3)

        def vec(v):
            out = pad.copy()
            out[:d] = v
            return out

        self.velocity = vec(sec.velocity)
        self.axis = vec(sec.axis)
        if sec.type == "rotate" and d == 2:
            self.axis = np.array([0.0, 0.0, 1.0])
        self.centre = vec(sec.centre)
        self.table = read_table(sec, key, scene) if sec.type == "table" else None
        self.d = d

    def at(self, t: float):
        s = self.sec
        tau = max(0.0, t - self.start)
        moving = t >= self.start
        eye, zero = np.eye(3), np.zeros(3)
        if s.type == "translate":
            return eye, self.velocity * tau, self.velocity if moving else zero, zero, zero
        if s.type == "sinusoid":
            u = self.axis / np.linalg.norm(self.axis)
            w = 2.0 * math.pi / s.period
            phase = math.radians(s.phase)
            # Displacement from the initial placement, so the wall starts where the scene puts it.
            disp = s.amplitude * (math.sin(w * tau + phase) - math.sin(phase)) * u
            vel = s.amplitude * w * math.cos(w * tau + phase) * u if moving else zero
            return eye, disp, vel, zero, zero
        if s.type == "rotate":
            u = self.axis / np.linalg.norm(self.axis)
            rate = math.radians(s.angular_velocity)
            return _axis_rotation(u, rate * tau), zero, zero, rate * u if moving else zero, self.centre
        # table: piecewise-linear displacement, its slope the velocity
        tt, table = t, self.table
        disp, vel = np.zeros(3), np.zeros(3)
        for a in range(self.d):
            disp[a] = np.interp(tt, table[:, 0], table[:, 1 + a]) - np.interp(0.0, table[:, 0], table[:, 1 + a])
        k = int(np.searchsorted(table[:, 0], tt, side="right")) - 1
        if 0 <= k < len(table) - 1:
            vel[: self.d] = (table[k + 1, 1:] - table[k, 1:]) / (table[k + 1, 0] - table[k, 0])
        return eye, disp, vel, zero, zero


def bodies_of(scene) -> list:
    """(boundary index, BodyMotion) of every moving boundary."""
    return [
        (i, BodyMotion(b.motion, f"boundaries[{i}].motion", scene))
        for i, b in enumerate(scene.boundaries)
        if b.motion is not None
    ]


def swept_bounds(scene, x_body: dict, end: float, samples: int = 400):
    """Lower and upper corners (3,) of every position the moving bodies' particles take over [0, end]."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for i, motion in bodies_of(scene):
        x0 = x_body[i]
        if len(x0) == 0:
            continue
        for t in np.linspace(0.0, end, samples):
            r, disp, _v, _w, c = motion.at(float(t))
            x = c + (x0 - c) @ r.T + disp
            lo, hi = np.minimum(lo, x.min(axis=0)), np.maximum(hi, x.max(axis=0))
    return lo, hi


class Motion:
    """Applies the scene's wall motions to a state at time t.

    Args:
        scene: The validated scene.
        model: Its particles (``model.bodies`` gives each boundary's id range).
        consts: The device constants (fluid count, periodic axes).
        device: Warp device.
    """

    def __init__(self, scene, model, consts, device):
        import warp as wp

        self.moving = bodies_of(scene)
        self.consts = consts
        self.device = device
        n_b = model.n - model.n_fluid
        body = np.full(n_b, -1, dtype=np.int32)
        names = list(model.bodies)
        for k, (i, _m) in enumerate(self.moving):
            first, end = model.bodies[names[i]]
            body[first - model.n_fluid : end - model.n_fluid] = k
        k = max(1, len(self.moving))
        self.body = wp.array(body, dtype=int, device=device)
        self.x_initial = wp.array(model.x[model.n_fluid :].astype(np.float32), dtype=wp.vec3, device=device)
        self.rotation = wp.zeros(k, dtype=wp.mat33, device=device)
        self.displacement = wp.zeros(k, dtype=wp.vec3, device=device)
        self.velocity = wp.zeros(k, dtype=wp.vec3, device=device)
        self.omega = wp.zeros(k, dtype=wp.vec3, device=device)
        self.centre = wp.zeros(k, dtype=wp.vec3, device=device)
        # For the Adami walls' hydrostatic term: each body's accelerations and its centre of rotation now.
        self.acceleration = wp.zeros(k, dtype=wp.vec3, device=device)
        self.alpha = wp.zeros(k, dtype=wp.vec3, device=device)  # angular: zero for every motion type there is
        self.centre_now = wp.zeros(k, dtype=wp.vec3, device=device)
        self.params = self._upload([m for _i, m in self.moving], device)
        self._time = wp.zeros(1, dtype=wp.float64, device=device)  # the host's time, for apply(t)

    @staticmethod
    def _upload(motions, device):
        """The bodies' motions as :class:`warp_sph.kernels.motion.BodyMotions` (one row each, tables flattened)."""
        import warp as wp

        from warp_sph.kernels import motion as km

        kinds = {"translate": km.MOTION_TRANSLATE, "sinusoid": km.MOTION_SINUSOID, "rotate": km.MOTION_ROTATE}
        rows = dict(kind=[], start=[], velocity=[], axis=[], centre=[], amplitude=[], angular_frequency=[], phase=[])
        rows.update(rate=[], first_row=[], rows=[])
        table_t, table_x = [0.0], [np.zeros(3)]  # one dummy row, so that no array is empty
        for m in motions:
            s = m.sec
            rows["kind"].append(int(kinds.get(s.type, km.MOTION_TABLE)))
            rows["start"].append(m.start)
            rows["velocity"].append(m.velocity)
            norm = np.linalg.norm(m.axis)
            rows["axis"].append(m.axis / norm if norm > 0.0 else m.axis)
            rows["centre"].append(m.centre)
            sinusoid, rotate = s.type == "sinusoid", s.type == "rotate"
            rows["amplitude"].append(float(s.amplitude) if sinusoid else 0.0)
            rows["angular_frequency"].append(2.0 * math.pi / s.period if sinusoid else 0.0)
            rows["phase"].append(math.radians(s.phase) if sinusoid else 0.0)
            rows["rate"].append(math.radians(s.angular_velocity) if rotate else 0.0)
            rows["first_row"].append(len(table_t))
            rows["rows"].append(0 if m.table is None else len(m.table))
            if m.table is not None:
                table_t.extend(m.table[:, 0].tolist())
                for row in m.table:
                    x = np.zeros(3)
                    x[: m.d] = row[1 : 1 + m.d]
                    table_x.append(x)
        p = km.BodyMotions()
        for key in ("kind", "first_row", "rows"):
            setattr(p, key, wp.array(np.array(rows[key], dtype=np.int32), dtype=int, device=device))
        for key in ("start", "amplitude", "angular_frequency", "phase", "rate"):
            setattr(p, key, wp.array(np.array(rows[key], dtype=np.float64), dtype=wp.float64, device=device))
        for key in ("velocity", "axis", "centre"):
            setattr(p, key, wp.array(np.array(rows[key], dtype=np.float64), dtype=wp.vec3d, device=device))
        p.table_t = wp.array(np.array(table_t, dtype=np.float64), dtype=wp.float64, device=device)
        p.table_x = wp.array(np.array(table_x, dtype=np.float64), dtype=wp.vec3d, device=device)
        return p

    def apply(self, state, t: float, n_active: int, time=None, slot: int = 0) -> None:
        """Places every moving body's particles of ``state`` at time ``t`` [s] with their velocities; or, with
        ``time`` (a float64 device array), at ``time[slot]`` (the device clock's, so nothing is read or written
        from the host and the placement can be captured in a CUDA graph)."""
        import warp as wp

        from warp_sph.kernels import motion as km

        if time is None:
            self._time.fill_(float(t))
            time, slot = self._time, 0
        wp.launch(
            km.place_bodies,
            len(self.rotation),
            inputs=[self.params, time, int(slot)],
            outputs=[
                self.rotation,
                self.displacement,
                self.velocity,
                self.omega,
                self.centre,
                self.acceleration,
                self.centre_now,
            ],
            device=self.device,
        )
        wp.launch(
            km.move_walls,
            n_active,
            inputs=[
                self.consts,
                state.ids,
                self.x_initial,
                self.body,
                self.rotation,
                self.displacement,
                self.velocity,
                self.omega,
                self.centre,
            ],
            outputs=[state.x, state.v],
            device=self.device,
        )
