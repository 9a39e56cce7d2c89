"""The captured step against the host loop: the same scene advanced frame by frame on the same device, once with
the time on the device (one CUDA graph per frame, ``warp_sph.clock``) and once from the host loop, which reads
the stable dt back every step. Prints steps per second of both, the speed-up, and whether the two runs ended
bit for bit equal; asserts nothing.

    python benchmarks/captured.py [--device cuda:0] [--scenes dam_break_2d dam_break_3d] [--frames 10 --fps 100]

The reference point: on an H100 the host read of dt costs about 0.06 ms per step, which matters most
where a step is short (small or 2D scenes).
"""

import argparse
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def advance(name, device, clock, frames, fps, dp):
    import warp as wp

    from warp_sph.references import scene_file
    from warp_sph.scene import load_scene
    from warp_sph.simulation import Simulation

    scene = load_scene(scene_file(name))
    if dp:
        scene.particle_spacing = dp
    sim = Simulation(scene, device=device)
    sim.device_clock = clock
    sim.advance_to(1.0 / fps)  # compilation and the graph's capture
    wp.synchronize_device(sim.device)
    steps, start = sim.steps, time.perf_counter()
    for k in range(2, frames + 2):
        sim.advance_to(k / fps)
    wp.synchronize_device(sim.device)
    elapsed = time.perf_counter() - start
    return sim, (sim.steps - steps) / elapsed, sim.captured_step


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--device", default=None, help="Warp device (default: cuda:0 if present, else cpu)")
    p.add_argument("--scenes", nargs="+", default=["dam_break_2d", "dam_break_3d"])
    p.add_argument("--dp", type=float, default=None, help="particle spacing [m] (default: each scene's)")
    p.add_argument("--frames", type=int, default=10)
    p.add_argument("--fps", type=float, default=100.0)
    args = p.parse_args(argv)
    import warp as wp

    from warp_sph.simulation import init_warp

    init_warp()
    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    clock = True  # on the CPU the device clock runs uncaptured, on a GPU as one graph per frame
    print(f"{args.frames} frames at {args.fps:g} fps after one untimed frame, on {device}")
    print("scene             particles  host steps/s  clock steps/s  speed-up  one graph  bit for bit")
    for name in args.scenes:
        host, host_rate, _ = advance(name, device, False, args.frames, args.fps, args.dp)
        dev, dev_rate, graph = advance(name, device, clock, args.frames, args.fps, args.dp)
        same = host.steps == dev.steps and all(
            np.array_equal(a, b) for a, b in zip(host.fluid().values(), dev.fluid().values(), strict=True)
        )
        n = host.n_fluid + host.n_boundary
        print(
            f"{name:16s}  {n:9d}  {host_rate:12.1f}  {dev_rate:13.1f}  {dev_rate / host_rate:7.2f}x  "
            f"{str(graph):>9s}  {str(same):>11s}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
