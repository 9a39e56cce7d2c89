"""``python -m warp_sph new SCENE.yaml [--dimensions 2|3]``: writes a commented starter scene that runs as it is.

The starter is a dam break in a small open tank with an obstacle and two probes: every section a scene usually
needs, each key commented with its unit, so that a newcomer edits numbers rather than starting from a blank
file. ``python -m warp_sph --help-scene`` lists every key.
"""

import argparse
import pathlib
import sys

TEMPLATE = """\
# {name}: a starter scene written by `python -m warp_sph new`. Edit the numbers, then run
#   python -m warp_sph {file} --check     (validate and count particles, run nothing)
#   python -m warp_sph {file}             (run; frames go to output.directory)
# Every key, with its unit and default: python -m warp_sph --help-scene
name: {name}
dimensions: {d}
particle_spacing: {dp}                # dp [m]: halve it for 2^{d} times the particles
domain: {{min: {lo}, max: {domain_hi}}}   # [m]: fluid leaving this box is removed and counted
gravity: {gravity}                    # [m/s^2]
material: {{density: 1000.0, viscosity: 1.0e-6}}   # water: rho0 [kg/m^3], kinematic viscosity [m^2/s]
solver:
  scheme: wcsph                       # wcsph (weakly compressible) or dfsph (divergence-free, larger steps)
  kernel: wendland_c2
  smoothing_ratio: 1.3                # h / dp
  sound_speed: auto                   # [m/s]; auto = 10 x the fastest expected speed (Mach 0.1)
  boundary_model: dynamic             # dynamic, adami or mdbc walls
fluid_blocks:                         # boxes of water on a lattice of spacing dp [m]
  - {{min: {lo}, max: {block_hi}, velocity: {zero}}}
boundaries:                           # walls: a tank, boxes, meshes (3D); each may move (motion:)
  - {{type: tank, min: {lo}, max: {tank_hi}, open_top: true}}
  - {{type: box, name: obstacle, min: {box_lo}, max: {box_hi}}}
time: {{end: 1.0}}                      # simulated time [s]
output: {{directory: out/{name}, fps: 25, formats: [vtk]}}   # frames per simulated second; vtk and/or usd
probes:                               # sampled into output.directory/probes.csv
  - {{type: front, axis: x}}            # the fluid's furthest x [m]
  - {{type: force, body: obstacle}}     # the water's force on the obstacle [N]
"""


def starter(path: pathlib.Path, dimensions: int) -> str:
    """The starter scene's text for a file at ``path`` in 2D or 3D."""
    d = dimensions

    def vec(*xs):
        return "[" + ", ".join(f"{x:g}" for x in xs) + "]"

    # A 1.6 m long tank, 0.8 m high (and 0.4 m wide in 3D); a column 0.4 m wide and 0.6 m high falls onto an
    # obstacle 0.1 m high near the far wall.
    across = (0.4,) if d == 3 else ()
    up = (0.0,) * (d - 1)
    return TEMPLATE.format(
        name=path.stem,
        file=path.name,
        d=d,
        dp=0.02 if d == 2 else 0.04,
        lo=vec(*(0.0,) * d),
        zero=vec(*(0.0,) * d),
        gravity=vec(*up, -9.81),
        domain_hi=vec(1.6, *across, 0.8),
        tank_hi=vec(1.6, *across, 0.8),
        block_hi=vec(0.4, *across, 0.6),
        box_lo=vec(1.2, *(0.1,) * (d - 2), 0.0),
        box_hi=vec(1.3, *(0.3,) * (d - 2), 0.1),
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m warp_sph new", description="Write a commented starter scene.")
    p.add_argument("scene", help="the scene file to write (YAML)")
    p.add_argument("--dimensions", type=int, choices=(2, 3), default=2, help="2 (default) or 3")
    p.add_argument("--force", action="store_true", help="overwrite the file if it exists")
    args = p.parse_args(argv)
    path = pathlib.Path(args.scene)
    if path.suffix.lower() not in (".yaml", ".yml"):
        print(f"error: {path}: a scene file ends in .yaml", file=sys.stderr)
        return 2
    if path.exists() and not args.force:
        print(f"error: {path} exists; choose another name or pass --force", file=sys.stderr)
        return 2
    try:
        path.write_text(starter(path, args.dimensions), encoding="utf-8")
    except OSError as err:
        print(f"error: cannot write {path}: {err}", file=sys.stderr)
        return 2
    print(f"wrote {path}: check it with `python -m warp_sph {path} --check`, run it with `python -m warp_sph {path}`")
    return 0
