"""Building a scene from a large mesh: a sphere of about 10^6 triangles filled with about 10^6 fluid particles.

    python benchmarks/mesh_sampling.py [--triangles 1e6] [--particles 1e6] [--device cpu]

Prints the time to read the mesh (pyvista) and validate the scene, and to build its particles (Warp's
winding-number queries on the device, the lattice and the wall-clash search on the host). Target: under
30 s on the CPU for 10^6 triangles and 10^6 particles.
"""

import argparse
import math
import pathlib
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--triangles", type=float, default=1e6)
    p.add_argument("--particles", type=float, default=1e6)
    p.add_argument("--device", default="cpu")
    args = p.parse_args(argv)
    import pyvista as pv
    import warp as wp

    from warp_sph.builder import build
    from warp_sph.scene import load_scene
    from warp_sph.simulation import init_warp

    init_warp()
    wp.set_device(args.device)
    res = int(math.sqrt(args.triangles / 2.0))  # a UV sphere of n x n/... has about 2 theta phi triangles
    radius = 0.5
    dp = (4.0 / 3.0 * math.pi * radius**3 / args.particles) ** (1.0 / 3.0)
    with tempfile.TemporaryDirectory() as tmp:
        sphere = pv.Sphere(radius=radius, center=(0.6, 0.6, 0.6), theta_resolution=2 * res, phi_resolution=res // 2)
        sphere.save(pathlib.Path(tmp) / "sphere.stl")
        data = {
            "dimensions": 3,
            "particle_spacing": dp,
            "domain": {"min": [0.0, 0.0, 0.0], "max": [1.2, 1.2, 1.2]},
            "gravity": [0.0, 0.0, -9.81],
            "fluid_blocks": [{"type": "mesh", "file": "sphere.stl"}],
            "time": {"end": 0.1},
        }
        t0 = time.perf_counter()
        scene = load_scene(data, base_dir=pathlib.Path(tmp))
        t1 = time.perf_counter()
        model = build(scene)
        t2 = time.perf_counter()
    print(f"mesh: {sphere.n_cells} triangles; dp = {dp:.4g} m; {model.n_fluid} fluid particles on {args.device}")
    print(f"read + validate: {t1 - t0:.2f} s; build (sampling included): {t2 - t1:.2f} s; total {t2 - t0:.2f} s")
    for line in model.geometry_log:
        print("  " + line)
    print(f"target: under 30 s on the CPU -> {'met' if t2 - t0 < 30.0 else 'missed'} ({t2 - t0:.1f} s)")


if __name__ == "__main__":
    main()
