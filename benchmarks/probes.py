"""Probe sampling against the step: SPHERIC Test 2's six gauges at 1 kHz, on the same device, in one run.

    python benchmarks/probes.py [--dp 0.012] [--device cuda:0] [--T 0.02] [--json FILE]

Runs ``scenes/dam_break_3d.yaml`` (its height probes H1-H4 and pressure sensors P1, P3) at spacing ``dp`` and
prints, after a warm-up advance that compiles everything: ms per step; ms per probe sample as
``warp_sph.probes.Probes`` takes it on the device (one pass over the fluid, a few sums copied back); ms to copy the
fluid to the host in id order (``Simulation.fluid``), which is what every sample cost before the probes moved to
the device, before any probe was evaluated (the baseline); and wall seconds per simulated second over ``T`` with
the probes sampled at the scene's 1 kHz and without probes.
"""

import argparse
import json
import pathlib
import sys
import time

import warp as wp

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from spheric2 import timed_steps  # noqa: E402 - after the path


def _advance(sim, span, sample):
    """Wall seconds to advance ``span`` [s], sampling the probes every ``1 / probe_fps`` with ``sample``."""
    period = 1.0 / float(sim.scene.output.probe_fps)
    t_end = sim.time + span
    t0 = time.perf_counter()
    while sim.time < t_end - 1e-12:
        sim.advance_to(min(t_end, sim.time + period))
        if sample is not None:
            sample()
    wp.synchronize_device(sim.device)
    return time.perf_counter() - t0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dp", type=float, default=0.012, help="particle spacing [m] (shipped 0.04; DualSPHysics' 0.006)")
    p.add_argument("--device", default=None)
    p.add_argument("--T", type=float, default=0.02, help="simulated seconds of each timed advance")
    p.add_argument("--json", help="write the row here")
    args = p.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    from warp_sph.probes import Probes
    from warp_sph.references import scene_file
    from warp_sph.scene import load_scene
    from warp_sph.simulation import Simulation

    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    scene = load_scene(scene_file("dam_break_3d"))
    scene.particle_spacing = args.dp
    scene.output.formats = []
    sim = Simulation(scene, device=device)
    probes = Probes(sim)
    _advance(sim, 0.002, probes.sample)  # compiles the step, the clock and the probes' kernels
    steps0 = sim.steps
    with_probes = _advance(sim, args.T, probes.sample)
    steps = sim.steps - steps0
    without = _advance(sim, args.T, None)
    row = {
        "device": f"{device} ({wp.get_device(device).name})",
        "dp_m": args.dp,
        "fluid": sim.n_fluid,
        "boundary": sim.n_boundary,
        "ms_per_step": 1e3 * without / max(sim.steps - steps0 - steps, 1),
        "ms_per_sample_device": 1e3 * timed_steps(probes.sample, sim.device, 20, 1) / 20,
        "ms_per_fluid_copy_baseline": 1e3 * timed_steps(sim.fluid, sim.device, 5, 1) / 5,
        "wall_per_sim_s_with_probes": with_probes / args.T,
        "wall_per_sim_s_without": without / args.T,
        "samples_per_sim_s": float(scene.output.probe_fps),
    }
    for k, v in row.items():
        print(f"{k:28s} {v:.4g}" if isinstance(v, float) else f"{k:28s} {v}")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(row, indent=1))


if __name__ == "__main__":
    main()
