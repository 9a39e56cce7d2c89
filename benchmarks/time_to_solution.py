"""Time to solution: WCSPH against DFSPH on the same dam break, at the same spacing, on the same device, in one run.

    python benchmarks/time_to_solution.py [--cases dam_break_2d dam_break_3d] [--device cpu] [--T 2.0]
                                          [--resolution-2d 40] [--dp-3d 0.04] [--both-loops]
                                          [--splishsplash-kernel] [--splishsplash] [--schemes wcsph dfsph]
                                          [--host-loop] [--json FILE]

Each case runs the shipped scene twice, once per scheme (DFSPH with its defaults; the scene's solver keys are those
of WCSPH and are not read by DFSPH), to T = t sqrt(2 g / a) (a: the column's width), and prints wall-s per
simulated second (after the first step, which compiles the kernels on a cold cache), steps, the mean dt, DFSPH's
iterations per step and mean density error, and the surge front at T against its reference: in 2D Koshizuka & Oka's
(1996) incompressible MPS computation (``warp_sph/data``), in 3D (SPHERIC Test 2, no front was measured) the WCSPH
run's front. Targets: DFSPH at least 5x less wall time per simulated second than WCSPH at the
same front accuracy, and on the CPU within 1.5x of SPlisHSPlasH's DFSPH at 1.3 ms of wall time per simulated second
per fluid particle (one thread, its own dam break of 59.3 k fluid particles, on this project's 2-core machine
kind), printed beside it. ``--splishsplash`` measures that baseline in the same run instead: SPlisHSPlasH's own dam
break (``benchmarks/splishsplash.py``, ``pip install pysplishsplash``) at the 3D case's spacing (particle radius
dp / 2) to the 3D case's end time, one thread. A figure per fluid particle and simulated second grows as dp
shrinks (dt follows dp), so only the same spacing compares. ``--splishsplash-kernel`` adds a DFSPH run with
SPlisHSPlasH's own kernel (cubic spline, support 2 dp), so that comparison is also made at its neighbour count.
``--schemes dfsph`` leaves WCSPH out (a spacing where WCSPH would take too long on the CPU). On a GPU both schemes step
on the device clock, one CUDA graph per advance (``warp_sph.clock``); ``--host-loop`` adds a DFSPH run stepped
from the host (its solves' flags read in batches, a launch per pass) as that graph's baseline.
"""

import argparse
import json
import math
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

G = 9.81
SPLISHSPLASH_MS_PER_SIM_S_PER_PARTICLE = 1.3
# The columns' widths a [m] (T = t sqrt(2 g / a)): Martin & Moyce's in 2D, SPHERIC Test 2's in 3D.
COLUMN = {"dam_break_2d": 0.05715, "dam_break_3d": 1.228}


def _front(sim, case):
    """Surge front position [m]: the largest x in 2D (the column stands at x = 0), in 3D the distance the water
    moved from its block's face towards x = 0."""
    x = sim.fluid()["position"][:, 0]
    return float(x.max()) if case == "dam_break_2d" else float(sim.scene.fluid_blocks[0].min[0] - x.min())


# SPlisHSPlasH's kernel (--splishsplash-kernel): the cubic spline with support 2 dp (h = dp; 33 neighbours in a full
# 3D lattice against 74 for the project's Wendland C2 at h = 1.3 dp).
SPLISHSPLASH_KERNEL = ("cubic_spline", 1.0)


def run(case, scheme, device, big_t, resolution_2d, dp_3d, lists=None, kernel=None, host_loop=False):
    """One run; ``lists`` (DFSPH): True passes over neighbour lists, False over the cells, None the device's
    default (``warp_sph.schemes.dfsph.LIST_DEVICES``); ``kernel``: (name, h / dp) instead of the scheme's default;
    ``host_loop``: stepped from the host, not on the device clock (where that is the device's default)."""
    import warp_sph.schemes.dfsph as dfsph
    from warp_sph.references import scene_file
    from warp_sph.scene import load_scene
    from warp_sph.simulation import Simulation

    default = dfsph.LIST_DEVICES
    if lists is not None:
        dfsph.LIST_DEVICES = ("cpu", "cuda") if lists else ()

    scene = load_scene(scene_file(case))
    a = COLUMN[case]
    scene.particle_spacing = a / resolution_2d if case == "dam_break_2d" else dp_3d
    scene.solver.scheme = scheme
    if kernel is not None:
        scene.solver.kernel, scene.solver.smoothing_ratio = kernel
    scene.output.formats = []
    sim = Simulation(scene, device=device)
    if host_loop:
        sim.device_clock = False
    t_end = big_t / math.sqrt(2 * G / a)
    # The first step compiles the scheme's kernels where the cache is cold (the first scheme run would also
    # compile the shared ones): it is left out of the clock, and the rates count from after it.
    sim.step()
    t0, steps0 = sim.time, sim.steps
    start = time.perf_counter()
    sim.advance_to(t_end)
    wall = time.perf_counter() - start
    simulated, steps = sim.time - t0, sim.steps - steps0
    stats = sim.scheme.stats()
    dfsph.LIST_DEVICES = default
    return {
        "case": case,
        "scheme": scheme
        + {None: "", True: " (lists)", False: " (cells)"}[lists]
        + ("" if kernel is None else f", {kernel[0]} h = {kernel[1]:g} dp")
        + (" (host loop)" if host_loop else ""),
        "captured": sim.captured_step,
        "fluid": sim.n_fluid,
        "boundary": sim.n_boundary,
        "simulated_s": simulated,
        "steps": steps,
        "mean_dt_s": simulated / steps,
        "wall_s": wall,
        "wall_per_sim_s": wall / simulated,
        "ms_per_sim_s_per_fluid_particle": 1e3 * wall / simulated / sim.n_fluid,
        "iterations": stats.get("mean_iterations"),
        "divergence_iterations": stats.get("mean_divergence_iterations"),
        "mean_density_error": stats.get("mean_density_error"),
        "front_over_a": _front(sim, case) / a,
        "T": big_t,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", nargs="+", default=["dam_break_2d", "dam_break_3d"])
    p.add_argument("--device", default=None)
    p.add_argument("--T", type=float, default=2.0, help="dimensionless end time T = t sqrt(2 g / a)")
    p.add_argument("--resolution-2d", type=int, default=40, help="a / dp of the 2D case (shipped: 40)")
    p.add_argument("--dp-3d", type=float, default=0.04, help="spacing of the 3D case [m] (shipped: 0.04)")
    p.add_argument(
        "--both-loops",
        action="store_true",
        help="run DFSPH twice, over neighbour lists and over the cells (the baseline of the lists)",
    )
    p.add_argument(
        "--splishsplash-kernel",
        action="store_true",
        help="also run DFSPH with SPlisHSPlasH's kernel (cubic spline, support 2 dp) for the comparison with it",
    )
    p.add_argument(
        "--splishsplash",
        action="store_true",
        help="measure SPlisHSPlasH's DFSPH dam break (pysplishsplash) at the 3D spacing in this run, one thread",
    )
    p.add_argument("--schemes", nargs="+", default=["wcsph", "dfsph"], choices=["wcsph", "dfsph"])
    p.add_argument(
        "--host-loop",
        action="store_true",
        help="also run DFSPH stepped from the host (on a GPU: the baseline of its captured step)",
    )
    p.add_argument("--json", help="write the rows here")
    args = p.parse_args(argv)
    import numpy as np
    import warp as wp

    from warp_sph.references import load_csv

    wp.config.quiet = True
    wp.init()
    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    print(f"device {device} ({wp.get_device(device).name}), T = {args.T}")
    rows = []
    baseline = {"ms_per_sim_s_per_fluid_particle": SPLISHSPLASH_MS_PER_SIM_S_PER_PARTICLE, "stored": True}
    if args.splishsplash and device != "cpu":
        print("--splishsplash: SPlisHSPlasH's baseline is a CPU one (one thread); not run on", device)
    if args.splishsplash and device == "cpu":
        import splishsplash

        if not splishsplash.available():
            sys.exit("--splishsplash needs SPlisHSPlasH's Python wheel: pip install -e '.[bench]'")
        t_end = args.T / math.sqrt(2 * G / COLUMN["dam_break_3d"])  # the 3D case's end time
        baseline = splishsplash.run(args.dp_3d / 2.0, t_end)
        rows.append(baseline)
        print(
            f"baseline {baseline['scheme']}: its DamBreakModel at particle radius {args.dp_3d / 2:g} m "
            f"({baseline['fluid']} fluid particles) to {baseline['simulated_s']:.3f} s: {baseline['wall_s']:.1f} s of "
            f"steps, {baseline['wall_per_sim_s']:.1f} wall-s per sim-s, mean dt {baseline['mean_dt_s']:.2e} s, "
            f"{baseline['iterations']:.1f} / {baseline['divergence_iterations']:.1f} iterations, "
            f"{baseline['ms_per_sim_s_per_fluid_particle']:.2f} ms per sim-s per fluid particle"
        )
    for case in args.cases:
        pair = {}
        if "wcsph" in args.schemes:
            pair["wcsph"] = run(case, "wcsph", device, args.T, args.resolution_2d, args.dp_3d)
        if "dfsph" in args.schemes:
            variants = [{"lists": lists} for lists in ((True, False) if args.both_loops else (None,))]
            variants += [{"host_loop": True}] if args.host_loop else []
            variants += [{"kernel": SPLISHSPLASH_KERNEL}] if args.splishsplash_kernel else []
            for options in variants:
                r = run(case, "dfsph", device, args.T, args.resolution_2d, args.dp_3d, **options)
                pair[r["scheme"]] = r
        dfsph = [k for k in pair if k != "wcsph"]
        if case == "dam_break_2d":
            ko = load_csv("koshizuka_oka_1996_mps_front.csv")
            ref, ref_name = float(np.interp(args.T, ko[:, 0], ko[:, 1])), "Koshizuka & Oka"
        elif "wcsph" in pair:
            ref, ref_name = pair["wcsph"]["front_over_a"], "WCSPH"
        else:
            ref, ref_name = math.nan, "WCSPH (not run)"
        for r in pair.values():
            r["front_reference"], r["front_reference_name"] = ref, ref_name
            r["front_error"] = r["front_over_a"] / ref - 1.0
            rows.append(r)
        for k in dfsph if "wcsph" in pair else ():
            pair[k]["speedup_over_wcsph"] = pair["wcsph"]["wall_per_sim_s"] / pair[k]["wall_per_sim_s"]
        first = next(iter(pair.values()))
        print(f"\n{case}: {first['fluid']} fluid + {first['boundary']} boundary particles")
        print(
            "| scheme | graph | steps | mean dt [s] | wall [s] | wall-s per sim-s | ms per sim-s per fluid particle "
            f"| iterations (density / divergence) | mean density error | front Z at T | vs {ref_name} |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        for s, r in pair.items():
            its = f"{r['iterations']:.1f} / {r['divergence_iterations']:.1f}" if r["iterations"] is not None else "-"
            err = f"{100 * r['mean_density_error']:.3f} %" if r["mean_density_error"] is not None else "-"
            print(
                f"| {s} | {'yes' if r['captured'] else 'no'} | {r['steps']} | {r['mean_dt_s']:.2e} | {r['wall_s']:.1f} "
                f"| {r['wall_per_sim_s']:.1f} "
                f"| {r['ms_per_sim_s_per_fluid_particle']:.2f} | {its} | {err} | {r['front_over_a']:.3f} "
                + (f"| {100 * r['front_error']:+.1f} % |" if math.isfinite(r["front_error"]) else "| - |")
            )
        for k in dfsph:
            r = pair[k]
            if "speedup_over_wcsph" in r:
                print(f"{k}: {r['speedup_over_wcsph']:.2f}x less wall time per simulated second than WCSPH (target 5x)")
            if device == "cpu" and (case == "dam_break_3d" or baseline.get("stored")):
                ms, base = r["ms_per_sim_s_per_fluid_particle"], baseline["ms_per_sim_s_per_fluid_particle"]
                where = (
                    "SPlisHSPlasH's figure, its own dam break of 59.3 k particles, not this run"
                    if baseline.get("stored")
                    else f"measured above, {baseline['fluid']} fluid particles at this spacing"
                )
                r["over_splishsplash"] = ms / base
                print(
                    f"{k}: {ms:.2f} ms per simulated second per fluid particle; SPlisHSPlasH (one thread; {where}): "
                    f"{base:.2f} ms (target: within 1.5x; {ms / base:.2f}x)"
                )
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
