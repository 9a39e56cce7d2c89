"""``python -m warp_sph validate [CASE]``: run a shipped validation case, compare it with its reference, and
write the numbers (CSV) and a plot (PNG) of simulation against reference; without a case, every case that the
device finishes in minutes.

Cases and targets:
    dam_break_2d    the surge front Z(T) within 3 % of Koshizuka & Oka's (1996) converged MPS front for
                    0.3 < T <= 3, the residual column H(tau) within 5 % of Martin & Moyce's (1952) for tau <= 1.85;
                    the front and column against Martin & Moyce over T, tau <= 3 for information (the experiment
                    lags every inviscid solver: its gate took time to lift); resolution = a / dp (default 40).
    hydrostatic_2d  probes at y = H/4, H/2, 3H/4 within 2 % of rho0 g (H - y) (mean over the last 0.5 s of
                    2 s), kinetic energy per unit volume at 2 s below 1e-5 rho0 g H, no fluid particle
                    inside a wall; resolution = H / dp (default 40).
    hydrostatic_corner_2d  the still tank with a step 0.1 m high in its bed (English et al. 2022): probes by the
                    step's convex corner, its side, its top and its foot, and one away from the walls, each within
                    1 % of rho0 g (H - y); the same energy and wall checks; resolution = H / dp (default 40).
    poiseuille_2d   Morris et al. (1997): profile L2 error < 1 % of v0 at steady state (t = 1 s), < 2 % at
                    t = 0.1 s and 0.2 s; resolution = L / dp (default 20).
    taylor_green_2d Re = 100 in a periodic unit box: decay rate of max|u| within 2 % of -8 pi^2 / Re over
                    t <= 1 s; resolution = L / dp (default 50).
    spheric2_3d     SPHERIC Test 2 (Kleefsman et al. 2005) to t = 1.5 s against the MARIN experiment: water
                    height gauges H1-H4, mean absolute error over t <= 1.5 s within 1 cm at dp <= 0.01 m,
                    2 cm coarser; arrival times at H3 and H2 (height > 2 cm, the experiment's bracketed by its
                    subsampled record); P1's pressure rise within 0.02 s of the experiment's 0.396 s; P1's
                    first peak within 25 % of the experiment's (P3's reported), P1's and P3's plateaus over
                    0.6-1.0 s within 10 % (warp_sph/data/marin_spheric2_pressure_summary.csv); no escaped
                    particle; resolution = 1 / dp in 1/m (default 25, dp = 0.04 m).
    wavemaker_2d    piston wave maker in depth d = 0.3 m, period T = 1 s, stroke S: wave height between 2 and
                    3 wavelengths from the piston within 5 % of first-order wave-maker theory, H / S =
                    2 (cosh 2kd - 1) / (sinh 2kd + 2kd) with omega^2 = g k tanh kd, and the wavelength within
                    3 % of 2 pi / k; resolution = H / dp, particles per wave height (default 10; the
                    shipped scene's dp = 0.01 m is 3).
Metrics without a target are printed for information. ``--convergence`` runs the case at half, one and
two times the resolution and tabulates every metric (``CASE_convergence.csv``).
Exit status 0 when every metric meets its target, 1 otherwise, 2 for bad arguments.
"""

import argparse
import csv
import math
import pathlib
import sys
import time

import numpy as np

from warp_sph.progress import Progress
from warp_sph.registry import SCHEMES

G = 9.81


# The time-stepping scheme the cases run (``validate --scheme``); None: each scene's own.
SCHEME = None
# WCSPH's wall model (``validate --boundary-model``); None: each scene's own.
BOUNDARY_MODEL = None
# SPHERIC Test 2's end time [s] (``validate --end-time``); None: 1.5 s.
END_TIME = None

# Solver keys a case sets when ``--scheme`` runs its scene under another scheme: the same physics in that scheme's
# terms. The still tank's WCSPH scene is damped by the artificial viscosity it leaves at its default (alpha =
# 0.01). DFSPH has none, and undamped, the noise each step's solve leaves keeps the tank's kinetic energy at 4e-5
# rho0 g H at H/40 (target 1e-5); XSPH 0.01 is its damping there (7e-6, the probes within 1.9 %;
# docs/validation.md, DFSPH).
SCHEME_KEYS = {("hydrostatic_2d", "dfsph"): {"xsph": 0.01}}


def _scheme_keys(name) -> dict:
    """The solver keys case ``name`` sets under ``--scheme`` (``SCHEME_KEYS``); none under its own scheme."""
    return SCHEME_KEYS.get((name, SCHEME), {}) if SCHEME is not None else {}


def _scene(name):
    from warp_sph.references import scene_file
    from warp_sph.scene import load_scene

    scene = load_scene(scene_file(name))
    if SCHEME is not None:
        # Every solver key is filled in (defaults), so the scene runs under another scheme with that scheme's
        # defaults; the keys of its own scheme are then not read.
        scene.solver.scheme = SCHEME
        for key, value in _scheme_keys(name).items():
            setattr(scene.solver, key, value)
    if BOUNDARY_MODEL is not None and scene.solver.scheme == "wcsph":
        scene.solver.boundary_model = BOUNDARY_MODEL
    return scene


def _probe_series(sim, times):
    """Samples the scene's probes at ``times`` [s], ascending (a time not after ``sim.time`` samples the current
    state). Returns the times reached and a dict probe name -> array of values."""
    from warp_sph.probes import Probes

    probes = Probes(sim)
    reached, values = [], []
    progress = Progress(sim, float(times[-1]), len(times) - 1, quiet=False, label="sample")
    for k, t in enumerate(times):
        if t > sim.time:
            sim.advance_to(t)
        reached.append(sim.time)
        values.append(probes.sample())
        progress(sim, k)
    values = np.array(values, dtype=float)
    return np.array(reached), {name: values[:, k] for k, name in enumerate(probes.names)}


def _reference(name):
    from warp_sph.references import load_csv

    return load_csv(name)


def dam_break_2d(resolution, device, out):
    from warp_sph.simulation import Simulation

    a = 0.05715
    scene = _scene("dam_break_2d")
    scene.particle_spacing = a / resolution
    mps = _reference("koshizuka_oka_1996_mps_front.csv")
    front = _reference("martin_moyce_1952_front_n2_2.csv")
    height = _reference("martin_moyce_1952_height_n2_2.csv")
    mps = mps[(mps[:, 0] > 0.3) & (mps[:, 0] <= 3.0)]  # before T = 0.3 the front has barely moved (Z - 1 < 0.1)
    front = front[front[:, 0] <= 3.0]
    height = height[height[:, 0] <= 3.0]
    scale_front, scale_height = math.sqrt(2 * G / a), math.sqrt(G / a)  # T = t sqrt(2 g / a), tau = t sqrt(g / a)
    sim = Simulation(scene, device=device)
    times = np.unique(np.concatenate([mps[:, 0] / scale_front, front[:, 0] / scale_front, height[:, 0] / scale_height]))
    _, series = _probe_series(sim, times)

    def at(T, scale):
        return np.searchsorted(times, T / scale)

    z_mps = series["front_x"][at(mps[:, 0], scale_front)] / a
    z = series["front_x"][at(front[:, 0], scale_front)] / a
    hh = series["height_back_wall"][at(height[:, 0], scale_height)] / (2 * a)
    rows = [("front_mps", T, ref, v) for T, ref, v in zip(mps[:, 0], mps[:, 1], z_mps, strict=True)]
    rows += [("front", T, ref, v) for T, ref, v in zip(front[:, 0], front[:, 1], z, strict=True)]
    rows += [("height", T, ref, v) for T, ref, v in zip(height[:, 0], height[:, 1], hh, strict=True)]
    early = height[:, 0] <= 1.85
    metrics = [
        ("front Z(T), 0.3 < T <= 3, against Koshizuka & Oka's MPS: max relative error", _max_rel(z_mps, mps), 0.03),
        (
            "residual height H(tau), tau <= 1.85, against Martin & Moyce: max relative error",
            _max_rel(hh[early], height[early]),
            0.05,
        ),
        ("front Z(T), T <= 3, against Martin & Moyce: max relative error", _max_rel(z, front), None),
        ("residual height H(tau), tau <= 3, against Martin & Moyce: max relative error", _max_rel(hh, height), None),
    ]
    plots = [
        ("T = t sqrt(2g/a)", "Z = front / a (Koshizuka & Oka, MPS)", mps[:, 0], mps[:, 1], z_mps),
        ("T = t sqrt(2g/a)", "Z = front / a (Martin & Moyce)", front[:, 0], front[:, 1], z),
        ("tau = t sqrt(g/a)", "H = height / 2a (Martin & Moyce)", height[:, 0], height[:, 1], hh),
    ]
    return sim, rows, metrics, plots


def _max_rel(sim_values, ref) -> float:
    """The largest |sim / reference - 1| over a reference's rows (time, value)."""
    return float(np.max(np.abs(sim_values - ref[:, 1]) / ref[:, 1]))


def hydrostatic_2d(resolution, device, out):
    return _hydrostatic("hydrostatic_2d", resolution, device)


def hydrostatic_corner_2d(resolution, device, out):
    return _hydrostatic("hydrostatic_corner_2d", resolution, device)


# Each still tank's pressure tolerance, and whether it is relative to rho0 g H (False) or to the probe's own
# rho0 g (H - y) (True).
HYDROSTATIC_TOLERANCE = {"hydrostatic_2d": (0.02, False), "hydrostatic_corner_2d": (0.01, True)}


def _hydrostatic(name, resolution, device):
    from warp_sph.simulation import Simulation

    scene = _scene(name)
    scene.particle_spacing = 0.4 / resolution
    tank = next(b for b in scene.boundaries if b.type == "tank")
    solids = [b for b in scene.boundaries if b.type == "box"]
    depth, width = max(b.max[1] for b in scene.fluid_blocks), tank.max[0] - tank.min[0]
    volume = width * depth - sum((b.max[0] - b.min[0]) * (b.max[1] - b.min[1]) for b in solids)
    gauges = [p for p in scene.probes if p.type == "pressure"]
    sim = Simulation(scene, device=device)
    # The mean over 1.5-2 s from a sample every 5 ms (every 50 ms before): a DFSPH step's pressure swings from step to
    # step (on the still tank at H/20 its deepest probe's standard deviation is 13 % of rho0 g H, alternating
    # between steps), so 11 samples would leave the mean +-4 % of noise; WCSPH's pressure is smooth and reads the
    # same either way.
    times = np.concatenate([0.05 * np.arange(1, 30), 1.5 + 0.005 * np.arange(101)])
    ts, series = _probe_series(sim, times)
    late = ts >= 1.5 - 1e-9
    scale = 1000.0 * G * depth
    tolerance, local = HYDROSTATIC_TOLERANCE[name]
    rows, metrics = [], []
    for gauge in gauges:
        x, y = gauge.point[0], gauge.point[1]
        ref = 1000.0 * G * (depth - y)
        mean = float(np.mean(series[gauge.name][late]))
        rows.append(("pressure", y, ref, mean))
        against = "rho0 g (H - y)" if local else "rho0 g H"
        metrics.append(
            (
                f"pressure at ({x:g}, {y:g}) m (mean over 1.5-2 s): error / {against}",
                abs(mean - ref) / (ref if local else scale),
                tolerance,
            )
        )
    metrics.append(("max speed at 2 s / sqrt(g H)", float(series["max_velocity"][-1]) / math.sqrt(G * depth), 0.05))
    # Kinetic energy per unit volume (the probe gives J per metre of depth) against rho0 g H.
    ke = series["kinetic_energy"] / volume / scale
    metrics.append(("kinetic energy per unit volume at 2 s / (rho0 g H)", float(ke[-1]), 1.0e-5))
    metrics.append(("peak kinetic energy per unit volume / (rho0 g H)", float(ke.max()), None))
    x = sim.fluid()["position"]
    inside = (x[:, 0] < tank.min[0]) | (x[:, 0] > tank.max[0]) | (x[:, 1] < tank.min[1])
    for b in solids:
        inside |= (x[:, 0] > b.min[0]) & (x[:, 0] < b.max[0]) & (x[:, 1] > b.min[1]) & (x[:, 1] < b.max[1])
    metrics.append(("fluid particles inside a wall at 2 s (the tank's faces, inside a box)", int(inside.sum()), 0))
    plots = [("time [s]", "pressure [Pa]", ts, None, np.column_stack([series[g.name] for g in gauges]))]
    return sim, rows, metrics, plots


def poiseuille_2d(resolution, device, out):
    from warp_sph.references import poiseuille_series
    from warp_sph.simulation import Simulation

    length, force, nu = 1e-3, 2e-4, 1e-6
    v0 = force * length**2 / (8 * nu)
    scene = _scene("poiseuille_2d")
    if resolution != 20:
        # Same construction at another spacing: fluid in [0, L], plates of four layers outside it.
        dp = length / resolution
        scene.particle_spacing = dp
        scene.domain.max = [10 * dp, length]
        scene.fluid_blocks[0].min, scene.fluid_blocks[0].max = [0.0, 0.0], [10 * dp, length]
        scene.boundaries[0].min, scene.boundaries[0].max = [0.0, -4 * dp], [10 * dp, 0.0]
        scene.boundaries[1].min, scene.boundaries[1].max = [0.0, length], [10 * dp, length + 4 * dp]
    sim = Simulation(scene, device=device)

    def series(y, t):
        return poiseuille_series(y, t, force, nu, length)

    rows, metrics, profiles = [], [], []
    for t, target in ((0.1, 0.02), (0.2, 0.02), (1.0, 0.01)):
        sim.advance_to(t)
        f = sim.fluid()
        y, vx = f["position"][:, 1].astype(float), f["velocity"][:, 0].astype(float)
        ref = series(y, t)
        err = float(np.sqrt(np.mean((vx - ref) ** 2)) / v0)
        order = np.argsort(y)
        rows += [
            (f"v_x at t = {t:g} s", yy, rr, vv) for yy, rr, vv in zip(y[order], ref[order], vx[order], strict=True)
        ]
        metrics.append((f"profile L2 error / v0 at t = {t:g} s", err, target))
        profiles.append((y[order], ref[order], vx[order], t))
    yy = np.linspace(0, length, 101)
    plots = [
        (
            "y [m]",
            "v_x [m/s]",
            [p[0] for p in profiles],
            [series(yy, p[3]) for p in profiles],
            [p[2] for p in profiles],
            yy,
        )
    ]
    return sim, rows, metrics, plots


def taylor_green_2d(resolution, device, out):
    from warp_sph.simulation import Simulation

    scene = _scene("taylor_green_2d")
    scene.particle_spacing = 1.0 / resolution
    field = scene.fluid_blocks[0].velocity_field
    u0, length, nu = field.amplitude, field.wavelength, scene.material.viscosity
    # u = U e^(bt) (...), b = -2 k^2 nu = -8 pi^2 / Re for L = 1 (Re = U L / nu)
    b = -8.0 * math.pi**2 * nu / length**2
    sim = Simulation(scene, device=device)
    end = scene.time.end
    ts, series = _probe_series(sim, end * np.arange(21) / 20)
    umax, ke = series["max_velocity"], series["kinetic_energy"]
    # Decay rates: least-squares slopes of log max|u| and log E_k over the 21 samples of 0 <= t <= end.
    rate_u = float(np.polyfit(ts, np.log(umax), 1)[0])
    rate_e = float(np.polyfit(ts, np.log(ke), 1)[0])
    ref_u = u0 * np.exp(b * ts)
    ref_e = ke[0] * np.exp(2 * b * ts)
    rows = [("max_velocity", t, r, v) for t, r, v in zip(ts, ref_u, umax, strict=True)]
    rows += [("kinetic_energy", t, r, v) for t, r, v in zip(ts, ref_e, ke, strict=True)]
    metrics = [
        (f"decay rate of max|u| over t <= {end:g} s: relative error (b = {b:.4f} 1/s)", abs(rate_u / b - 1), 0.02),
        ("decay rate of kinetic energy (2b): relative error", abs(rate_e / (2 * b) - 1), None),
        ("max|u| at the end / U exp(b t): relative error", abs(umax[-1] / ref_u[-1] - 1), None),
    ]
    plots = [("t [s]", "max |u| [m/s]", ts, ref_u, umax), ("t [s]", "kinetic energy [J/m]", ts, ref_e, ke)]
    return sim, rows, metrics, plots


# SPHERIC Test 2 (Kleefsman et al. 2005): the experiment's pressure rise at P1, and the gauges' arrival level.
SPHERIC2_P1_IMPACT = 0.396  # [s]
ARRIVAL_LEVEL = 0.02  # a gauge is wet once its height passes this [m]


def _crossing(t, y, level):
    """First time the series passes ``level`` (linear between samples), NaN if never."""
    above = np.flatnonzero(np.nan_to_num(y, nan=-np.inf) > level)
    if len(above) == 0:
        return math.nan
    k = int(above[0])
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (level - y[k - 1]) / (y[k] - y[k - 1]) * (t[k] - t[k - 1]))


# The experiment's pressure summary (warp_sph/data/marin_spheric2_pressure_summary.csv) and the targets it is
# judged by: each first peak is the largest filtered pressure in its window [s].
PEAK_WINDOW = {"P1": (0.35, 0.55), "P3": (0.40, 0.60)}
PEAK_TOLERANCE = {"P1": 0.25, "P3": None}  # relative; None: reported only
PLATEAU_TOLERANCE = 0.10


def spheric2_3d(resolution, device, out):
    from warp_sph.probes import ProbeWriter
    from warp_sph.simulation import Simulation

    scene = _scene("dam_break_3d")
    dp = 1.0 / resolution
    scene.particle_spacing = dp
    sim = Simulation(scene, device=device)
    writer = ProbeWriter(sim, out)
    sim.run(END_TIME or 1.5, on_sample=writer)
    writer.close()
    rows, metrics, plots = spheric2_metrics(out / "probes.csv", dp)
    metrics.append(("fluid particles escaped", len(sim.escaped), 0))
    return sim, rows, metrics, plots


def spheric2_metrics(probes_csv, dp):
    """The SPHERIC Test 2 comparison of a run's ``probes.csv`` (spacing ``dp`` [m]) with the MARIN record:
    ``(rows, metrics, plots)`` as the validate cases return them."""
    data = np.genfromtxt(probes_csv, delimiter=",", names=True)
    t = data["time"]
    exp = _reference("marin_spheric2_heights.csv")
    t_end = min(1.5, round(float(t[-1]), 3))
    exp = exp[exp[:, 0] <= t_end + 1e-9]
    target = 0.01 if dp <= 0.01 + 1e-12 else 0.02
    rows, metrics, plots = [], [], []
    for k, gauge in enumerate(("H1", "H2", "H3", "H4")):
        h = np.interp(exp[:, 0], t, data[gauge])
        rows += [(gauge, te, he, hs) for te, he, hs in zip(exp[:, 0], exp[:, k + 1], h, strict=True)]
        mae = float(np.mean(np.abs(h - exp[:, k + 1])))
        metrics.append((f"{gauge}: mean absolute height error over t <= {t_end:g} s [m]", mae, target))
        plots.append(("t [s]", f"{gauge} [m]", t, exp[:, k + 1], data[gauge], exp[:, 0]))
        wetted = f"{gauge}_wetted"
        if wetted in data.dtype.names:  # the wire gauge's reading (height probe, mode: wetted), for comparison
            hw = np.interp(exp[:, 0], t, data[wetted])
            rows += [(wetted, te, he, hs) for te, he, hs in zip(exp[:, 0], exp[:, k + 1], hw, strict=True)]
            metrics.append(
                (
                    f"{wetted}: mean absolute height error over t <= {t_end:g} s [m]",
                    float(np.mean(np.abs(hw - exp[:, k + 1]))),
                    None,
                )
            )
    for k, gauge in ((2, "H3"), (1, "H2")):
        # The shipped record is subsampled in windows, so the experiment's arrival is only bracketed.
        wet = np.flatnonzero(exp[:, k + 1] > ARRIVAL_LEVEL)
        lo = exp[wet[0] - 1, 0] if len(wet) and wet[0] > 0 else math.nan
        hi = exp[wet[0], 0] if len(wet) else math.nan
        arrival = _crossing(t, data[gauge], ARRIVAL_LEVEL)
        metrics.append(
            (f"{gauge}: arrival time (height > 2 cm) [s]; experiment between {lo:g} and {hi:g} s", arrival, None)
        )
    scale = 1000.0 * G * 0.55
    summary = {
        (int(g), int(q)): (value, when) for g, q, value, when in _reference("marin_spheric2_pressure_summary.csv")
    }
    for gauge in ("P1", "P3"):
        p = data[gauge]
        impact = _crossing(t, p, 0.1 * scale)
        if gauge == "P1":
            metrics.append(
                (
                    f"P1: impact time (p > 0.1 rho0 g H) - experiment's {SPHERIC2_P1_IMPACT} s [s]",
                    abs(impact - SPHERIC2_P1_IMPACT),
                    0.02,
                )
            )
        else:
            metrics.append(("P3: impact time (p > 0.1 rho0 g H) [s]", impact, None))
        number = int(gauge[1])
        lo, hi = PEAK_WINDOW[gauge]
        window = (t >= lo) & (t <= hi)
        peak = float(np.nanmax(p[window])) / scale if np.any(window) else math.nan
        when = float(t[window][np.nanargmax(p[window])]) if np.any(window) else math.nan
        exp_peak, exp_when = summary[(number, 0)]
        metrics.append(
            (
                f"{gauge}: first peak / rho0 g H, {peak:.3g} at {when:.3f} s against the experiment's {exp_peak:g} at "
                f"{exp_when:g} s: relative error",
                abs(peak / exp_peak - 1.0),
                PEAK_TOLERANCE[gauge],
            )
        )
        plateau_t = (t >= 0.6) & (t <= 1.0)
        plateau = float(np.nanmean(p[plateau_t])) / scale if t[-1] >= 1.0 - 1e-9 else math.nan
        exp_plateau = summary[(number, 1)][0]
        metrics.append(
            (
                f"{gauge}: plateau 0.6-1.0 s / rho0 g H, {plateau:.3g} against the experiment's {exp_plateau:g}: "
                "relative error",
                abs(plateau / exp_plateau - 1.0),
                PLATEAU_TOLERANCE,
            )
        )
        metrics.append((f"{gauge}: largest (filtered) [Pa]", float(np.nanmax(p)), None))
        rows += [(gauge, ti, math.nan, pi) for ti, pi in zip(t, p, strict=True)]
        plots.append(("t [s]", f"{gauge} [Pa]", t, None, p))
    return rows, metrics, plots


def wave_theory(depth: float, period: float, stroke: float):
    """First-order piston wave-maker theory (Dean & Dalrymple 1991): wavenumber k [1/m] from
    omega^2 = g k tanh(k d), wavelength 2 pi / k [m], and wave height H = S 2 (cosh 2kd - 1) / (sinh 2kd + 2kd)
    [m]; with the group velocity [m/s] the waves' front travels at."""
    w = 2.0 * math.pi / period
    k = w * w / G
    for _ in range(200):  # fixed point of k = omega^2 / (g tanh kd): converges for every depth
        k = w * w / (G * math.tanh(k * depth))
    kd = k * depth
    height = stroke * 2.0 * (math.cosh(2 * kd) - 1.0) / (math.sinh(2 * kd) + 2 * kd)
    group = 0.5 * (1.0 + 2 * kd / math.sinh(2 * kd)) * w / k
    return k, 2.0 * math.pi / k, height, group


def wave_metrics(t, series: dict, positions: dict, depth, period, stroke, end):
    """Wave height and wavelength from height-probe time series: each probe's height is the mean crest-to-trough
    range per period over the window from its position's arrival time (x / c_g + 2 T) to ``end``; the
    wavelength is 2 pi / k from the phase difference of the first and last probes' first harmonics, k dx (the
    longest baseline, where a phase error at either probe weighs least).

    Returns:
        ``(rows, metrics)`` in the validate cases' form.
    """
    k, length, height, group = wave_theory(depth, period, stroke)
    rows, metrics, windows = [], [], {}
    for name, x in positions.items():
        start = x / group + 2.0 * period
        sel = (t >= start) & (t <= end)
        windows[name] = sel
        y = series[name]
        ranges = []
        t0 = start
        while t0 + period <= end + 1e-9:
            w = (t >= t0) & (t < t0 + period)
            if np.count_nonzero(w) > 3:
                ranges.append(float(y[w].max() - y[w].min()))
            t0 += period
        measured = float(np.mean(ranges)) if ranges else math.nan
        rows += [(f"{name} [m]", float(tt), "", float(yy)) for tt, yy in zip(t[sel], y[sel], strict=True)]
        metrics.append(
            (
                f"{name}: |wave height / theory - 1| (measured {measured:.4g} m over {len(ranges)} periods; "
                f"theory {height:.4g} m)",
                abs(measured / height - 1.0) if ranges else math.nan,
                0.05,
            )
        )
    names = list(positions)
    a, b = names[0], names[-1]
    # Phase of each probe's first harmonic, fitted over its own window: eta = alpha cos(omega t) +
    # beta sin(omega t) + c, so that k x = atan2(alpha, -beta) for a wave eta ~ sin(k x - omega t).
    omega = 2.0 * math.pi / period
    phase = {}
    for name in (a, b):
        sel = windows[name]
        tt = t[sel]
        basis = np.stack([np.cos(omega * tt), np.sin(omega * tt), np.ones_like(tt)], axis=1)
        (alpha, beta, _c), *_ = np.linalg.lstsq(basis, series[name][sel], rcond=None)
        phase[name] = math.atan2(alpha, -beta)
    distance = positions[b] - positions[a]
    # k distance = the phase difference + 2 pi n: the n nearest the theory's k (unambiguous while k errs by less
    # than pi / (k distance): 50 % over a wavelength).
    dphi = phase[b] - phase[a]
    n = round((k * distance - dphi) / (2.0 * math.pi))
    measured_k = (dphi + 2.0 * math.pi * n) / distance
    measured_length = 2.0 * math.pi / measured_k if measured_k > 0 else math.nan
    metrics.append(
        (
            f"|wavelength / theory - 1| (measured {measured_length:.4g} m from {a} to {b}; theory {length:.4g} m)",
            abs(measured_length / length - 1.0),
            0.03,
        )
    )
    return rows, metrics


def wavemaker_2d(resolution, device, out):
    from warp_sph.simulation import Simulation

    scene = _scene("wavemaker_2d")
    piston = next(b for b in scene.boundaries if b.motion is not None)
    depth, period = scene.fluid_blocks[0].max[1], piston.motion.period
    stroke = 2.0 * piston.motion.amplitude
    _k, _length, height, _group = wave_theory(depth, period, stroke)
    scene.particle_spacing = height / resolution
    sim = Simulation(scene, device=device)
    positions = {p.name: p.position[0] for p in scene.probes if p.type == "height"}
    times = np.arange(0.0, scene.time.end + 1e-9, 0.01)
    reached, series = _probe_series(sim, times)
    rows, metrics = wave_metrics(reached, series, positions, depth, period, stroke, scene.time.end)
    plots = [("t [s]", "height [m]", reached, None, np.stack([series[n] for n in positions], axis=1))]
    return sim, rows, metrics, plots


# Each case: its function, its default resolution, and the wall time of one run at that resolution on a
# 2-core CPU [s] (docs/validation.md, "validate without a case": measured, but for spheric2_3d, estimated from
# its step count and the CPU's particle-step rate, and wavemaker_2d, from its first 0.01 s). A case slower than
# QUICK_CPU_SECONDS on the CPU is left out of ``validate`` without a case there and named with its time.
CASES = {
    "dam_break_2d": (dam_break_2d, 40, 134),
    "hydrostatic_2d": (hydrostatic_2d, 40, 94),
    "hydrostatic_corner_2d": (hydrostatic_corner_2d, 40, 83),
    "poiseuille_2d": (poiseuille_2d, 20, 4),
    "taylor_green_2d": (taylor_green_2d, 50, 50),
    "spheric2_3d": (spheric2_3d, 25, 1200),
    "wavemaker_2d": (wavemaker_2d, 10, 28800),
}
QUICK_CPU_SECONDS = 300


def _plot(plots, path, title):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, axes = plt.subplots(1, len(plots), figsize=(5.5 * len(plots), 4), squeeze=False)
    for ax, p in zip(axes[0], plots, strict=True):
        xlabel, ylabel, x, ref, sim = p[:5]
        if isinstance(x, list):  # several profiles (poiseuille)
            yy = p[5]
            for xi, ri, si in zip(x, ref, sim, strict=True):
                ax.plot(yy, ri, "k-", lw=1)
                ax.plot(xi, si, "o", ms=3)
        else:
            if ref is not None:
                ref_x = p[5] if len(p) > 5 else x  # the reference's own sample times, if it has them
                ax.plot(ref_x, ref, "ks", label="reference")
            sims = np.atleast_2d(np.asarray(sim).T).T if np.ndim(sim) == 2 else np.asarray(sim)[:, None]
            for k in range(sims.shape[1]):
                ax.plot(x, sims[:, k], "-", label="warp_sph" if sims.shape[1] == 1 else f"probe {k}")
            ax.legend()
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return True


def _run_case(case, res, device, out):
    """Runs one case at one resolution; writes its CSV and plot, prints its metrics; returns (metrics, ok)."""
    func = CASES[case][0]
    start = time.perf_counter()
    sim, rows, metrics, plots = func(res, device, out)
    wall = time.perf_counter() - start
    with open(out / f"{case}_{res}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["quantity", "x", "reference", "warp_sph"])
        w.writerows(rows)
    title = f"{case}, resolution {res}, {sim.n_fluid} fluid particles, {sim.device}"
    if BOUNDARY_MODEL is not None and sim.scene.solver.scheme == "wcsph":
        title += f", {BOUNDARY_MODEL} walls"
    keys = _scheme_keys(case)
    if keys:
        title += ", " + ", ".join(f"solver.{k} = {v:g}" for k, v in keys.items())
    plotted = _plot(plots, out / f"{case}_{res}.png", title) if plots else False
    if plots and not plotted:
        print("no plot: matplotlib is not installed (pip install -e '.[plot]')")
    print(f"{title}: {sim.steps} steps in {wall:.1f} s")
    ok = True
    for name, value, target in metrics:
        if target is None:
            print(f"  {name}: {value:.4g} (no target)")
            continue
        good = value <= target
        ok &= good
        print(f"  {name}: {value:.4g} (target {target:g}) {'PASS' if good else 'FAIL'}")
    print(f"numbers in {out / f'{case}_{res}.csv'}" + (f", plot {out / f'{case}_{res}.png'}" if plotted else ""))
    return metrics, ok


def _cases_text() -> str:
    """The module docstring's case list, as plain text for ``validate --help``."""
    doc = __doc__.split("Cases and targets", 1)[1].split("\n", 1)[1]
    return "cases and targets:\n" + doc.replace("``", "")


def default_out(case: str) -> pathlib.Path:
    """Where a case writes without ``--out``: beside the runs of its scene (``validation/CASE`` in the parent of
    the scene's output directory, e.g. ``scenes/out/validation/dam_break_2d`` in a checkout), or
    ``validation/CASE`` in the current directory when the scene lives inside an installed package."""
    import warp_sph
    from warp_sph.io.output import resolve_directory

    scene = _scene(case)
    package = pathlib.Path(warp_sph.__file__).resolve().parent
    if package in pathlib.Path(scene.base_dir).resolve().parents:
        return pathlib.Path("validation") / case
    return resolve_directory(scene).parent / "validation" / case


def _device_kind(device) -> str:
    from warp_sph.simulation import default_device

    return "gpu" if (device or default_device()).startswith("cuda") else "cpu"


def _run_all(args) -> int:
    """``validate`` without a case: every case at its default resolution that this device finishes in minutes
    (on a GPU every case; on the CPU those within QUICK_CPU_SECONDS); the others named with their time."""
    quick = _device_kind(args.device) == "gpu"
    chosen, skipped = [], []
    for case, (_func, _res, cpu_s) in CASES.items():
        (chosen if quick or cpu_s <= QUICK_CPU_SECONDS else skipped).append((case, cpu_s))
    total = sum(t for _c, t in chosen)
    print(
        f"validate: {len(chosen)} cases on {args.device or 'the default device'} (about {total / 60:.0f} min on a "
        f"2-core CPU): {', '.join(c for c, _t in chosen)}"
    )
    for case, cpu_s in skipped:
        print(
            f"  not run here: {case} (about {cpu_s / 60:.0f} min on a 2-core CPU; under a minute on a GPU: "
            f"python -m warp_sph validate {case} --device cuda:0)"
        )
    results = []
    for case, _t in chosen:
        out = pathlib.Path(args.out) / case if args.out else default_out(case)
        out.mkdir(parents=True, exist_ok=True)
        results.append((case, _run_case(case, CASES[case][1], args.device, out)[1]))
    print("summary: " + ", ".join(f"{c} {'PASS' if ok else 'FAIL'}" for c, ok in results))
    return 0 if all(ok for _c, ok in results) else 1


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m warp_sph validate",
        description="Run shipped validation cases against their references; write the numbers (CSV) and a plot\n"
        "(PNG) of simulation against reference. Without a case: every case this device finishes in minutes.",
        epilog=_cases_text(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("case", nargs="?", choices=sorted(CASES), help="the case (default: every quick case)")
    p.add_argument("--device", help="Warp device, cpu or cuda:0 (default: the GPU if there is one)")
    p.add_argument("--resolution", type=int, help="particles per reference length (see the case list)")
    p.add_argument("--convergence", action="store_true", help="also run at half and twice the resolution")
    p.add_argument("--out", help="output directory (default: validation/CASE beside the scene's own runs)")
    p.add_argument(
        "--scheme", choices=sorted(SCHEMES), help="run the case with this solver.scheme (default: the scene's)"
    )
    p.add_argument(
        "--boundary-model",
        choices=("dynamic", "adami", "mdbc"),
        help="run the case with this WCSPH solver.boundary_model (default: the scene's)",
    )
    p.add_argument("--end-time", type=float, help="spheric2_3d: simulate to this time [s] (default 1.5)")
    args = p.parse_args(argv)
    global SCHEME, BOUNDARY_MODEL, END_TIME
    SCHEME, BOUNDARY_MODEL, END_TIME = args.scheme, args.boundary_model, args.end_time
    from warp_sph.errors import SceneError, SimulationError

    if args.case is None:
        if args.resolution or args.convergence:
            print("error: --resolution and --convergence need a case", file=sys.stderr)
            return 2
        try:
            return _run_all(args)
        except SimulationError as err:
            print(f"error: {err}", file=sys.stderr)
            return 1
    res = args.resolution or CASES[args.case][1]
    if res < 3 or (args.convergence and res < 8):
        print(f"error: --resolution must be >= {8 if args.convergence else 3}, got {res}", file=sys.stderr)
        return 2
    out = pathlib.Path(args.out) if args.out else default_out(args.case)
    out.mkdir(parents=True, exist_ok=True)

    try:
        if not args.convergence:
            return 0 if _run_case(args.case, res, args.device, out)[1] else 1
        runs = [(r, *_run_case(args.case, r, args.device, out)) for r in (res // 2, res, 2 * res)]
    except SceneError as err:
        print(f"error: resolution {res}: {err}", file=sys.stderr)
        return 2
    except SimulationError as err:  # as the main command reports a stopped run: one line, exit 1
        print(f"error: {args.case} at resolution {res}: {err}", file=sys.stderr)
        return 1
    table, ok = [], True
    for r, metrics, good in runs:
        ok &= good
        table += [(r, name, value, "" if target is None else target) for name, value, target in metrics]
    with open(out / f"{args.case}_convergence.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["resolution", "metric", "value", "target"])
        w.writerows(table)
    print(f"convergence of {args.case} (resolution: value per metric):")
    for name in dict.fromkeys(row[1] for row in table):
        print(f"  {name}: " + ", ".join(f"{r}: {v:.4g}" for r, n, v, _t in table if n == name))
    return 0 if ok else 1
