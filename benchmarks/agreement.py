"""CPU/GPU agreement on a small scene, for machines where one process cannot run both devices.

    python benchmarks/agreement.py --device cuda:0 --save gpu.npz      # on the GPU machine
    python benchmarks/agreement.py --device cpu --compare gpu.npz      # on any machine

Runs a 5 x 10 dp column collapsing in a tank for 0.05 s (about 400 steps) with each integrator and
compares fluid positions and velocities. fp32 sums taken in another order differ by rounding only, so the
expected agreement is far inside 1e-3 dp and 1e-3 sqrt(g H) (the bounds of tests/test_physics.py's
test_cpu_and_gpu_agree, which runs when one process sees both devices).
"""

import argparse
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

SCENE = {
    "dimensions": 2,
    "particle_spacing": 0.01,
    "domain": {"min": [0.0, 0.0], "max": [0.2, 0.2]},
    "gravity": [0.0, -9.81],
    "fluid_blocks": [{"min": [0.0, 0.0], "max": [0.05, 0.1]}],
    "boundaries": [{"type": "tank", "min": [0.0, 0.0], "max": [0.2, 0.2], "open_top": True}],
    "time": {"end": 0.05},
}


def run(device):
    from warp_sph.scene import load_scene
    from warp_sph.simulation import Simulation

    out = {}
    for integrator in ("symplectic", "verlet"):
        data = dict(SCENE, solver={"integrator": integrator})
        sim = Simulation(load_scene(data), device=device)
        sim.advance_to(0.05)
        f = sim.fluid()
        out[f"{integrator}_position"] = f["position"]
        out[f"{integrator}_velocity"] = f["velocity"]
        out[f"{integrator}_steps"] = np.array(sim.steps)
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--save", help="write this device's results to an .npz file")
    p.add_argument("--compare", help="compare this device's results with an .npz file from another device")
    args = p.parse_args(argv)
    mine = run(args.device)
    if args.save:
        np.savez(args.save, **mine)
    if args.compare:
        other = np.load(args.compare)
        dp, scale = 0.01, np.sqrt(9.81 * 0.1)
        ok = True
        for integrator in ("symplectic", "verlet"):
            dx = np.abs(mine[f"{integrator}_position"] - other[f"{integrator}_position"]).max()
            dv = np.abs(mine[f"{integrator}_velocity"] - other[f"{integrator}_velocity"]).max()
            steps = (int(mine[f"{integrator}_steps"]), int(other[f"{integrator}_steps"]))
            good = dx < 1e-3 * dp and dv < 1e-3 * scale
            ok &= good
            print(
                f"{integrator}: steps {steps}, max |dx| = {dx:.3g} m ({dx / dp:.2g} dp), "
                f"max |dv| = {dv:.3g} m/s ({dv / scale:.2g} sqrt(gH)): {'agree' if good else 'DIFFER'}"
            )
        sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
