"""Times the solver on SPHERIC Test 2 (scenes/dam_break_3d.yaml) at a given spacing, with Warp's own
``example_sph`` timed in the same run, on the same device, as the baseline.

    python benchmarks/dam_break_3d.py --dp 0.02 --device cuda:0 --steps 50 [--json FILE]

Prints particles, mean neighbours, ms per step, steps/s, particle-steps/s (fluid + boundary particles, as
DualSPHysics counts them) and device bytes per particle. Imports no exporter (no pxr, no pyvista).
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


def _mem_used(device):
    try:
        return wp.get_mempool_used_mem_current(device) if device.is_cuda else None
    except Exception:
        return None


def mean_neighbours(sim, sample=20000):
    """Mean number of neighbours inside the kernel support over the particles with fluid around."""
    from warp_sph.kernels import wcsph as kw

    n = sim.n_fluid
    idx = np.linspace(0, n - 1, min(n, sample)).astype(np.int64)
    count = wp.zeros(len(sim.state.position), dtype=int, device=sim.device)
    lists = wp.zeros((len(sim.state.position), 1), dtype=int, device=sim.device)
    sim.solver.grid.build(sim.state.position, sim.solver.params.kernel.support)
    wp.launch(
        kw.list_neighbors,
        len(sim.state.position),
        inputs=[sim.solver.grid.id, sim.state.position, sim.solver.params.kernel.support],
        outputs=[count, lists],
        device=sim.device,
    )
    return float(count.numpy()[idx].mean())


def bench_warp_sph(dp, device, steps, warmup):
    sys.path.insert(0, str(ROOT))
    from warp_sph.scene import load_scene
    from warp_sph.simulation import Simulation

    scene = load_scene(ROOT / "scenes" / "dam_break_3d.yaml")
    scene.particle_spacing = dp
    before = _mem_used(device)
    t0 = time.perf_counter()
    sim = Simulation(scene, device=device)
    wp.synchronize_device(device)
    setup = time.perf_counter() - t0
    after = _mem_used(device)
    for _ in range(warmup):
        sim.step()
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    wp.synchronize_device(device)
    elapsed = time.perf_counter() - t0
    n = sim.n_fluid + sim.n_boundary
    nbytes = (after - before) / n if before is not None and after is not None else None
    return {
        "code": "warp_sph (symplectic, 2 force passes/step)",
        "particles": n,
        "fluid": sim.n_fluid,
        "boundary": sim.n_boundary,
        "neighbours": mean_neighbours(sim),
        "ms_per_step": 1e3 * elapsed / steps,
        "steps_per_s": steps / elapsed,
        "particle_steps_per_s": n * steps / elapsed,
        "bytes_per_particle": nbytes,
        "setup_s": setup,
        "simulated_time_s": sim.time,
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
        for _ in range(warmup):
            ex.step()
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        for _ in range(steps):
            ex.step()
        wp.synchronize_device(device)
        elapsed = time.perf_counter() - t0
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
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dp", type=float, default=0.02, help="particle spacing [m]")
    p.add_argument("--device", default=None, help="Warp device (default: cuda:0 if present, else cpu)")
    p.add_argument("--steps", type=int, default=50, help="timed steps")
    p.add_argument("--warmup", type=int, default=5, help="untimed steps first (compilation, caches)")
    p.add_argument("--no-baseline", action="store_true", help="skip Warp's example_sph")
    p.add_argument("--json", help="also write the rows as JSON to this file")
    args = p.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    device = wp.get_device(args.device or ("cuda:0" if wp.is_cuda_available() else "cpu"))
    rows = [bench_warp_sph(args.dp, device, args.steps, args.warmup)]
    if not args.no_baseline:
        rows.append(bench_example_sph(rows[0]["particles"], device, args.steps, args.warmup))
    print(
        f"SPHERIC Test 2, dp = {args.dp} m, {args.steps} steps after {args.warmup} warm-up, on {device} ({device.name})"
    )
    cols = ("particles", 10), ("neigh", 6), ("ms/step", 9), ("steps/s", 9), ("particle-steps/s", 17), ("B/part", 7)
    print(f"{'code':44s} " + " ".join(f"{c:>{w}s}" for c, w in cols))
    for r in rows:
        neigh = f"{r['neighbours']:.1f}" if r["neighbours"] is not None else "-"
        bpp = f"{r['bytes_per_particle']:.0f}" if r["bytes_per_particle"] is not None else "-"
        print(
            f"{r['code']:44s} {r['particles']:>10d} {neigh:>6s} {r['ms_per_step']:>9.3f} {r['steps_per_s']:>9.1f} "
            f"{r['particle_steps_per_s']:>17.3e} {bpp:>7s}"
        )
    if len(rows) > 1:
        ratio = rows[0]["particle_steps_per_s"] / rows[1]["particle_steps_per_s"]
        print(f"ratio warp_sph / example_sph particle-steps/s: {ratio:.2f}")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps({"device": device.name, "dp": args.dp, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
