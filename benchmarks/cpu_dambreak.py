"""CPU throughput on DualSPHysics' own example case, CaseDambreak, beside DualSPHysics' figures.

    python benchmarks/cpu_dambreak.py [--steps 10] [--warmup 2] [--device cpu]

Runs ``scenes/case_dambreak_3d.yaml`` (DualSPHysics' settings: dp = 0.0085 m, cubic spline with h = sqrt(3) dp,
c0 = 34.3 m/s, artificial viscosity 0.1, no density diffusion, Verlet) for a fixed number of steps and
prints fluid-particle-steps per second with the stage split. Rows: the scene as shipped (wall layers that
cover the kernel support) and, as a cost diagnostic only, the same walls one layer thick as DualSPHysics
builds them (too thin for this support: not a configuration to simulate with). Baselines: DualSPHysics 5.4
on this project's 2-core machine kind, as measured for the throughput target (128,310 fluid + 43,186
boundary particles): 0.805 s per step on one thread (1.6e5 fluid-particle-steps/s), 0.419 s on two (3.1e5).
"""

import argparse
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

DUALSPHYSICS = {"1 thread": 128310 / 0.805, "2 threads": 128310 / 0.419}


def bench(layers, device, steps, warmup):
    import warp as wp

    from warp_sph.references import scene_file
    from warp_sph.scene import load_scene
    from warp_sph.schemes.base import StageTimer
    from warp_sph.simulation import Simulation

    scene = load_scene(scene_file("case_dambreak_3d"))
    for b in scene.boundaries:
        b.layers = layers
    t0 = time.perf_counter()
    sim = Simulation(scene, device=device)
    setup = time.perf_counter() - t0
    for _ in range(warmup):
        sim.step()
    sim.scheme.timer = StageTimer(sim.device)
    wp.synchronize_device(sim.device)
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    wp.synchronize_device(sim.device)
    elapsed = time.perf_counter() - t0
    stages = {k: v / steps for k, v in sim.scheme.timer.seconds.items()}
    return {
        "walls": f"{layers} layer(s)" if layers != "auto" else "auto (cover the support)",
        "fluid": sim.n_fluid,
        "boundary": sim.n_boundary,
        "s_per_step": elapsed / steps,
        "stages": stages,
        "fluid_steps_per_s": sim.n_fluid * steps / elapsed,
        "setup_s": setup,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=10, help="timed steps")
    p.add_argument("--warmup", type=int, default=2, help="untimed steps first (compilation)")
    p.add_argument("--device", default="cpu")
    args = p.parse_args(argv)
    from warp_sph.simulation import init_warp

    init_warp()
    rows = [bench(layers, args.device, args.steps, args.warmup) for layers in ("auto", 1)]
    print(f"CaseDambreak (DualSPHysics' example), {args.steps} steps after {args.warmup}, on {args.device}")
    print(f"{'code':44s} {'fluid':>8s} {'boundary':>9s} {'s/step':>7s} {'forces':>7s} {'fluid-steps/s':>14s}")
    for r in rows:
        print(
            f"{'warp_sph, walls ' + r['walls']:44s} {r['fluid']:8d} {r['boundary']:9d} {r['s_per_step']:7.3f} "
            f"{r['stages'].get('forces', float('nan')):7.3f} {r['fluid_steps_per_s']:14.3e}"
        )
    for name, rate in DUALSPHYSICS.items():
        print(
            f"{'DualSPHysics 5.4 CPU, ' + name + ' (baseline)':44s} {128310:8d} {43186:9d} "
            f"{128310 / rate:7.3f} {'-':>7s} {rate:14.3e}"
        )
    best = rows[0]["fluid_steps_per_s"]
    print(f"warp_sph (shipped walls) / DualSPHysics one thread: {best / DUALSPHYSICS['1 thread']:.2f}")


if __name__ == "__main__":
    main()
