"""CPU/GPU agreement on a small scene, for machines where one process cannot run both devices.

    python benchmarks/agreement.py --device cuda:0 --save gpu.npz      # on the GPU machine
    python benchmarks/agreement.py --device cpu --compare gpu.npz      # on any machine

Runs a 5 x 10 dp column collapsing in a tank for 0.05 s (about 400 steps) with each integrator and
compares fluid positions and velocities. fp32 sums taken in another order differ by rounding only, so the
expected agreement is far inside 1e-3 dp and 1e-3 sqrt(g H) (the bounds of tests/test_physics.py's
test_cpu_and_gpu_agree, which runs when one process sees both devices).

A shipped scene, stepped a fixed number of times (the wave maker and the mixer):

    python benchmarks/agreement.py --scene scenes/mixer_3d.yaml --steps 100 --save-meshes meshes.npz   # here
    python benchmarks/agreement.py --scene scenes/mixer_3d.yaml --steps 100 --meshes meshes.npz \
        --device cuda:0 --save mixer_gpu.npz                                                       # GPU machine
    python benchmarks/agreement.py --scene scenes/mixer_3d.yaml --steps 100 --compare mixer_gpu.npz

The GPU machine has no pyvista, so the triangles of the scene's mesh files travel as arrays (``--meshes``).
Each step's dt comes from the state, so the two devices may pick dt differing in the last bits; the comparison
reports the time reached beside the fluid's and the moving walls' positions, in dp and sqrt(g d) units.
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


def run_scene(path, steps, device, meshes=None):
    """Steps a scene file ``steps`` times; returns the fluid's and boundary's x and v and the time reached."""
    from warp_sph import geometry
    from warp_sph.scene import load_scene
    from warp_sph.simulation import Simulation

    if meshes:
        stored = np.load(meshes)

        def read(file, prim, key, source):  # the triangles that --save-meshes read on a machine with pyvista
            return stored[f"{file.name}_points"], stored[f"{file.name}_triangles"]

        geometry._read_triangles = read
    sim = Simulation(load_scene(path), device=device)
    for _ in range(steps):
        sim.step()
    f, b = sim.fluid(), sim.boundary()
    return {
        "fluid_position": f["position"],
        "fluid_velocity": f["velocity"],
        "boundary_position": b["position"],
        "time": np.array(sim.time),
        "dp": np.array(sim.scene.particle_spacing),
        "scale": np.array(np.sqrt(np.linalg.norm(sim.scene.gravity) * _depth(sim))),
    }


def _depth(sim):
    """The deepest fluid block's height along gravity [m]: the velocity scale is sqrt(g depth)."""
    axis = int(np.argmax(np.abs(sim.scene.gravity)))
    return max(b.max[axis] - b.min[axis] for b in sim.scene.fluid_blocks if hasattr(b, "max") and b.max)


def save_meshes(path, out):
    """Writes the triangles of every mesh file the scene names, read with pyvista here, to ``out``."""
    from warp_sph import geometry
    from warp_sph.scene import load_scene

    scene = load_scene(path)
    arrays = {}
    for section in list(scene.boundaries) + list(scene.fluid_blocks):
        if getattr(section, "file", None):
            file = pathlib.Path(path).parent / section.file
            pts, tris = geometry._read_triangles(file, getattr(section, "prim", None), "mesh", str(path))
            arrays[f"{file.name}_points"], arrays[f"{file.name}_triangles"] = pts, tris
    np.savez(out, **arrays)
    print(f"{len(arrays) // 2} mesh file(s) written to {out}")


def compare_scene(mine, other):
    dp, scale = float(mine["dp"]), float(mine["scale"])
    dt_time = abs(float(mine["time"]) - float(other["time"]))
    dx = np.abs(mine["fluid_position"] - other["fluid_position"]).max()
    dv = np.abs(mine["fluid_velocity"] - other["fluid_velocity"]).max()
    dw = np.abs(mine["boundary_position"] - other["boundary_position"]).max()
    good = dx < 1e-3 * dp and dv < 1e-3 * scale and dw < 1e-3 * dp
    print(
        f"time {float(mine['time']):.6g} s vs {float(other['time']):.6g} s (|dt| {dt_time:.3g} s); "
        f"fluid max |dx| = {dx:.3g} m ({dx / dp:.2g} dp), max |dv| = {dv:.3g} m/s ({dv / scale:.2g} sqrt(g d)); "
        f"walls max |dx| = {dw:.3g} m ({dw / dp:.2g} dp): {'agree' if good else 'DIFFER'}"
    )
    return good


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--save", help="write this device's results to an .npz file")
    p.add_argument("--compare", help="compare this device's results with an .npz file from another device")
    p.add_argument("--scene", help="a scene file to step --steps times instead of the small column")
    p.add_argument("--steps", type=int, default=100, help="steps of --scene (default 100)")
    p.add_argument("--meshes", help="read the scene's mesh files from this .npz (machines without pyvista)")
    p.add_argument("--save-meshes", help="write the scene's mesh triangles to this .npz and stop")
    args = p.parse_args(argv)
    if args.scene:
        if args.save_meshes:
            save_meshes(args.scene, args.save_meshes)
            return
        mine = run_scene(args.scene, args.steps, args.device, args.meshes)
        if args.save:
            np.savez(args.save, **mine)
        if args.compare:
            sys.exit(0 if compare_scene(mine, np.load(args.compare)) else 1)
        return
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
