"""Writes the meshes the shipped scenes use (run from anywhere: ``python scenes/meshes/make_meshes.py``).

spheric2_box.stl: SPHERIC Test 2's box obstacle (Kleefsman et al. 2005), 0.161 x 0.403 x 0.161 m at
x = 0.6635 m, y = 0.2985 m on the tank floor, the ``box`` boundary of ``scenes/dam_break_3d.yaml``.
"""

import pathlib

import pyvista as pv

HERE = pathlib.Path(__file__).resolve().parent


def main():
    box = pv.Box(bounds=(0.6635, 0.8245, 0.2985, 0.7015, 0.0, 0.161)).triangulate()
    box.save(HERE / "spheric2_box.stl", binary=False)


if __name__ == "__main__":
    main()
