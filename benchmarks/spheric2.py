"""SPHERIC Test 2 throughput: warp_sph against Warp's own ``example_sph``, on the same device, in one run.

    python benchmarks/spheric2.py --dp 0.006 --steps 200 --device cuda:0 [--json FILE]

Runs ``scenes/dam_break_3d.yaml`` (Kleefsman et al. 2005) at spacing ``dp`` for a fixed number of steps
after a warm-up, with the DualSPHysics benchmark settings by default (Wendland C2, h = 2 dp, Verlet, fp32),
and prints one table: particles (fluid, boundary), mean neighbours, ms per step split by stage
(neighbour sort/reorder, forces, integration; measured in a separate synchronised pass), steps/s,
particle-steps/s (fluid + boundary particles, as DualSPHysics counts them) and device bytes per particle
(measured from the memory pool on a GPU, and as the arrays add up, `B/acct`, on any device).
Rows: warp_sph with the chosen integrator (one row per wall model of ``--walls``, each step's cost against the
first's), warp_sph with the other one, and example_sph at about the same
particle count; with ``--dfsph-steps N``, DFSPH on the same case (time per step, dt, iterations per step, wall
seconds per simulated second beside WCSPH's). On a GPU it also prints the forces stage's pairs/s and the rates
kernel's registers and theoretical occupancy. Imports no exporter (no pxr, no pyvista).
"""

import argparse
import contextlib
import io
import json
import pathlib
import sys
import time

import numpy as np
import warp as wp

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

# Published on one H100 SXM for this case at dp = 0.006 (DualSPHysics 5.4): particle-steps per second.
DUALSPHYSICS_H100 = 3.44e8


def _mem_used(device):
    try:
        return wp.get_mempool_used_mem_current(device) if device.is_cuda else None
    except Exception:
        return None


def timed_steps(step, device, steps, warmup):
    """Seconds for ``steps`` calls of ``step`` after ``warmup`` untimed ones, the device synchronised."""
    for _ in range(warmup):
        step()
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    wp.synchronize_device(device)
    return time.perf_counter() - t0


def mean_neighbours(sim, sample=20000):
    """Mean number of particles inside the kernel support of a fluid particle (self excluded)."""
    from warp_sph.cells import list_neighbours

    scheme = sim.scheme
    scheme.sort(sim.state)
    perm = scheme.cells.perm.numpy()
    x = wp.array(sim.state.x.numpy()[perm], dtype=wp.vec3, device=sim.device)
    count, _ = list_neighbours(scheme.cells, x, sim.model.support, width=1)
    fluid = np.flatnonzero(sim.state.ids.numpy()[perm] < sim.n_fluid)
    pick = fluid[np.linspace(0, len(fluid) - 1, min(len(fluid), sample)).astype(np.int64)]
    return float(count[pick].mean())


def rates_occupancy(sim, device):
    """Registers per thread of the scheme's rates kernel and the theoretical occupancy they allow (resident warps
    over the SM's 64; 65,536 registers per SM, allocated per warp in units of 256), or (None, None) on the CPU."""
    if not device.is_cuda:
        return None, None
    from warp_sph.kernels.neighbours import neighbour_kernel

    spec = sim.scheme.rates_pass
    block = spec.block_dim or 256
    kernel = neighbour_kernel(spec, bool(sim.scheme.cells.grid.periodic), scan_ahead=True)
    regs = wp.get_cuda_kernel_properties(kernel, device, block_dim=block)["register_count"]
    per_warp = -(-regs * 32 // 256) * 256
    warps_per_block = block // 32
    blocks = min(32, (65536 // per_warp) // warps_per_block)
    return regs, min(64, blocks * warps_per_block) / 64


def bench_warp_sph(
    dp, ratio, integrator, device, steps, warmup, profile_steps, scheme="wcsph", lists=None, walls="dynamic"
):
    """One warp_sph row; ``lists`` (DFSPH): True passes over neighbour lists, False over the cells, None the
    device's default (``warp_sph.schemes.dfsph.LIST_DEVICES``); ``walls``: WCSPH's ``solver.boundary_model``."""
    import warp_sph.schemes.dfsph as dfsph
    from warp_sph.scene import load_scene
    from warp_sph.simulation import Simulation

    default_lists = dfsph.LIST_DEVICES
    if lists is not None:
        dfsph.LIST_DEVICES = ("cpu", "cuda") if lists else ()

    scene = load_scene(ROOT / "scenes" / "dam_break_3d.yaml")
    scene.particle_spacing = dp
    scene.solver.smoothing_ratio = ratio
    scene.solver.scheme = scheme
    if scheme == "wcsph":
        scene.solver.integrator = integrator
        scene.solver.boundary_model = walls
    before = _mem_used(device)
    t0 = time.perf_counter()
    sim = Simulation(scene, device=device)
    dfsph.LIST_DEVICES = default_lists
    wp.synchronize_device(device)
    setup = time.perf_counter() - t0
    after = _mem_used(device)
    for _ in range(warmup):
        sim.step()
    t_start = sim.time
    if scheme == "dfsph":
        sim.scheme.reset_totals()  # the timed steps' iterations only
    per_step = []  # DFSPH: each timed step's density iterations (read after the step, which waits for its dt anyway)

    def step():
        sim.step()
        if scheme == "dfsph":
            per_step.append(sim.scheme.last["iterations"])

    elapsed = timed_steps(step, device, steps, 0)
    simulated = sim.time - t_start
    stats = sim.scheme.stats() if scheme == "dfsph" else {}
    from warp_sph.schemes.base import StageTimer

    sim.scheme.timer = StageTimer(device)
    for _ in range(profile_steps):
        sim.step()
    stages = {k: 1e3 * v / profile_steps for k, v in sim.scheme.timer.seconds.items()}
    sim.scheme.timer = StageTimer()
    n = sim.n_fluid + sim.n_boundary
    neighbours = mean_neighbours(sim)
    regs, occupancy = rates_occupancy(sim, device) if scheme == "wcsph" else (None, None)
    return {
        "code": f"warp_sph {integrator}, h/dp {ratio:g}" + ("" if walls == "dynamic" else f", {walls}")
        if scheme == "wcsph"
        else f"warp_sph DFSPH {'lists' if sim.scheme.listed else 'cells'}, h/dp {ratio:g}",
        "scheme": scheme,
        "stages_ms": stages,
        "mean_dt_s": simulated / steps,
        "wall_per_sim_s": elapsed / simulated,
        "iterations": stats.get("mean_iterations"),
        "divergence_iterations": stats.get("mean_divergence_iterations"),
        "iterations_per_step": per_step,
        "particles": n,
        "fluid": sim.n_fluid,
        "boundary": sim.n_boundary,
        "neighbours": neighbours,
        "ms_per_step": 1e3 * elapsed / steps,
        "ms_neighbours": stages.get("neighbours"),
        "ms_forces": stages.get("forces"),
        "ms_integrate": stages.get("integrate"),
        "steps_per_s": steps / elapsed,
        "particle_steps_per_s": n * steps / elapsed,
        "bytes_per_particle": (after - before) / n if before is not None and after is not None else None,
        # What the arrays' sizes add up to (Simulation.device_bytes): known on the CPU too, where no pool reports.
        "accounted_bytes_per_particle": sim.device_bytes / n,
        "cells_per_support": sim.scheme.cells.cells_per_support,
        # Fluid pairs per second in the forces stage (each particle's neighbours, itself included).
        "pairs_per_s": n * neighbours / (1e-3 * stages["forces"])
        if stages.get("forces") and scheme == "wcsph"
        else None,
        "rates_registers": regs,
        "rates_occupancy": occupancy,
        "setup_s": setup,
    }


def bench_example_sph(n_target, device, steps, warmup):
    """Warp's example_sph (Mueller et al. 2003, about 7 neighbours) at about ``n_target`` particles."""
    from warp.examples.core import example_sph

    sl = (32000.0 / n_target) ** (1.0 / 3.0)  # the example's particle count is 32000 / smoothing_length^3

    class Sized(example_sph.Example):
        # The example fixes its smoothing length in __init__; this property makes it the one we ask for.
        smoothing_length = property(lambda self: sl, lambda self, value: None)

    with wp.ScopedDevice(device), contextlib.redirect_stdout(io.StringIO()):
        ex = Sized(stage_path=None)
        ex.sim_step_to_frame_ratio = 1
        elapsed = timed_steps(ex.step, device, steps, warmup)
    return {
        "code": "warp example_sph (baseline)",
        "particles": ex.n,
        "fluid": ex.n,
        "boundary": 0,
        "neighbours": None,
        "ms_per_step": 1e3 * elapsed / steps,
        "steps_per_s": steps / elapsed,
        "particle_steps_per_s": ex.n * steps / elapsed,
        "bytes_per_particle": None,
        "accounted_bytes_per_particle": None,
    }


def _fmt(v, spec):
    return "-" if v is None else format(v, spec)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dp", type=float, default=0.02, help="particle spacing [m] (DualSPHysics' case: 0.006)")
    p.add_argument("--smoothing-ratio", type=float, default=2.0, help="h / dp (DualSPHysics' case: 2)")
    p.add_argument("--integrator", choices=("verlet", "symplectic"), default="verlet")
    p.add_argument("--device", default=None, help="Warp device (default: cuda:0 if present, else cpu)")
    p.add_argument("--steps", type=int, default=200, help="timed steps")
    p.add_argument("--warmup", type=int, default=10, help="untimed steps first (compilation, caches)")
    p.add_argument("--profile-steps", type=int, default=20, help="synchronised steps for the stage split")
    p.add_argument("--no-compare", action="store_true", help="skip the other integrator and example_sph")
    p.add_argument("--json", help="also write the table as JSON to this file")
    p.add_argument(
        "--walls",
        default="dynamic",
        help="comma-separated WCSPH wall models (dynamic, adami, mdbc): a row each with the chosen integrator, "
        "side by side with the first",
    )
    p.add_argument("--dfsph-steps", type=int, default=0, help="also time this many DFSPH steps of the same case")
    p.add_argument("--dfsph-both-loops", action="store_true", help="DFSPH over neighbour lists and over the cells")
    p.add_argument(
        "--cells-per-support",
        type=int,
        choices=(1, 2, 3, 4),
        help="cell width support/K instead of the device's choice (whatever the cell table's size)",
    )
    args = p.parse_args(argv)
    from warp_sph import cells
    from warp_sph.simulation import init_warp

    init_warp()
    device = wp.get_device(args.device or ("cuda:0" if wp.is_cuda_available() else "cpu"))
    if args.cells_per_support:
        kind = "cuda" if device.is_cuda else "cpu"
        cells.CELLS_PER_SUPPORT[kind] = (args.cells_per_support,)
        cells.CELLS_PER_PARTICLE[kind] = 32
    bench = (device, args.steps, args.warmup)
    walls = args.walls.split(",")
    rows = [
        bench_warp_sph(args.dp, args.smoothing_ratio, args.integrator, *bench, args.profile_steps, walls=w)
        for w in walls
    ]
    if not args.no_compare:
        other = "symplectic" if args.integrator == "verlet" else "verlet"
        rows.append(bench_warp_sph(args.dp, args.smoothing_ratio, other, *bench, args.profile_steps))
        rows.append(bench_example_sph(rows[0]["particles"], *bench))
    for lists in ((True, False) if args.dfsph_both_loops else (None,)) if args.dfsph_steps else ():
        dfsph_bench = (device, args.dfsph_steps, 2, 3)
        rows.append(bench_warp_sph(args.dp, args.smoothing_ratio, None, *dfsph_bench, scheme="dfsph", lists=lists))
    print(
        f"SPHERIC Test 2, dp = {args.dp} m, {args.steps} steps after {args.warmup} warm-up, on {device} "
        f"({device.name}), cells of support/{rows[0]['cells_per_support']}"
    )
    cols = [
        ("particles", 10, "d"),
        ("fluid", 9, "d"),
        ("boundary", 9, "d"),
        ("neigh", 6, ".1f"),
        ("ms/step", 8, ".3f"),
        ("sort", 7, ".3f"),
        ("forces", 7, ".3f"),
        ("integr", 7, ".3f"),
        ("steps/s", 8, ".1f"),
        ("p-steps/s", 10, ".3e"),
        ("B/part", 6, ".0f"),
        ("B/acct", 6, ".0f"),
    ]
    keys = [
        "particles",
        "fluid",
        "boundary",
        "neighbours",
        "ms_per_step",
        "ms_neighbours",
        "ms_forces",
        "ms_integrate",
        "steps_per_s",
        "particle_steps_per_s",
        "bytes_per_particle",
        "accounted_bytes_per_particle",
    ]
    print(f"{'code':36s} " + " ".join(f"{c:>{w}s}" for c, w, _ in cols))
    for r in rows:
        cells = [_fmt(r.get(k), spec).rjust(w) for k, (_, w, spec) in zip(keys, cols, strict=True)]
        print(f"{r['code']:36s} " + " ".join(cells))
    for r in rows[1 : len(walls)]:
        print(f"{r['code']}: {r['ms_per_step'] / rows[0]['ms_per_step']:.3f}x the step of {rows[0]['code']}")
    best = rows[0]["particle_steps_per_s"]
    print(
        f"ratio to DualSPHysics 5.4 on an H100 at dp = 0.006 ({DUALSPHYSICS_H100:.3g} particle-steps/s): "
        f"{best / DUALSPHYSICS_H100:.2f}"
    )
    for r in rows:
        if r.get("pairs_per_s"):
            print(
                f"{r['code']}: forces stage {r['pairs_per_s']:.3g} pairs/s; rates kernel "
                f"{_fmt(r.get('rates_registers'), 'd')} registers/thread, theoretical occupancy "
                f"{_fmt(r.get('rates_occupancy'), '.0%')}"
            )
    print("time to solution (same case): dt, wall seconds per simulated second; DFSPH's iterations per step")
    for r in rows:
        if r.get("scheme"):
            its = ""
            if r["iterations"] is not None:
                its = f", {r['iterations']:.1f} density / {r['divergence_iterations']:.1f} divergence iterations"
                its += f" (density per step: {' '.join(map(str, r['iterations_per_step']))})"
            print(f"{r['code']}: dt {r['mean_dt_s']:.3e} s, {r['wall_per_sim_s']:.1f} wall-s per sim-s{its}")
        if r.get("scheme") == "dfsph":
            print(f"{r['code']} stages [ms/step]: " + ", ".join(f"{k} {v:.2f}" for k, v in r["stages_ms"].items()))
    if args.json:
        out = {"device": device.name, "dp": args.dp, "smoothing_ratio": args.smoothing_ratio, "rows": rows}
        pathlib.Path(args.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
