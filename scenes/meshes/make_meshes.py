"""Writes the meshes the shipped scenes use (run from anywhere: ``python scenes/meshes/make_meshes.py``).

spheric2_box.stl: SPHERIC Test 2's box obstacle (Kleefsman et al. 2005), 0.161 x 0.403 x 0.161 m at
x = 0.6635 m, y = 0.2985 m on the tank floor, the ``box`` boundary of ``scenes/dam_break_3d.yaml``.
paddle.stl: the mixer's paddle, two crossed blades 0.24 x 0.04 x 0.12 m on a shaft of radius 0.02 m, axis
along z through the origin (``scenes/mixer_3d.yaml`` places it); overlapping closed parts, so the
winding-number inside test sees their union.
"""

import pathlib

import pyvista as pv

HERE = pathlib.Path(__file__).resolve().parent


def main():
    box = pv.Box(bounds=(0.6635, 0.8245, 0.2985, 0.7015, 0.0, 0.161)).triangulate()
    box.save(HERE / "spheric2_box.stl", binary=False)
    blade_x = pv.Box(bounds=(-0.12, 0.12, -0.02, 0.02, 0.02, 0.14))
    blade_y = pv.Box(bounds=(-0.02, 0.02, -0.12, 0.12, 0.02, 0.14))
    shaft = pv.Cylinder(center=(0.0, 0.0, 0.2), direction=(0.0, 0.0, 1.0), radius=0.02, height=0.4, resolution=24)
    paddle = (blade_x.triangulate() + blade_y.triangulate() + shaft.triangulate()).clean()
    paddle.save(HERE / "paddle.stl", binary=False)


if __name__ == "__main__":
    main()
