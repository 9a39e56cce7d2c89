"""Reference data and analytic solutions used by the validation cases and their tests.

The data files and the shipped scenes are package data, so an installed warp_sph finds them from any
directory (``pip install .`` then ``python -m warp_sph validate CASE``).
"""

import importlib.resources
import math
import pathlib

import numpy as np


def data_file(name: str) -> pathlib.Path:
    """Path of a shipped reference file (``warp_sph/data/NAME``)."""
    return pathlib.Path(str(importlib.resources.files("warp_sph") / "data" / name))


def scene_file(name: str) -> pathlib.Path:
    """Path of a shipped scene (``scenes/NAME.yaml``, installed as ``warp_sph.scenes``)."""
    return pathlib.Path(str(importlib.resources.files("warp_sph.scenes") / f"{name}.yaml"))


def load_csv(name: str) -> np.ndarray:
    """A shipped reference table as floats (comment lines start with #, then one header line)."""
    path = data_file(name)
    with open(path, encoding="utf-8") as f:
        lines = [line for line in f if not line.startswith("#")]
    return np.loadtxt(lines[1:], delimiter=",", ndmin=2)


def poiseuille_series(y, t, force, nu, length, terms=50):
    """Start-up of plane Poiseuille flow between plates at y = 0 and y = L (Morris, Fox & Zhu 1997):

    v_x(y, t) = F/(2 nu) y (L - y)
                - sum_{n>=0} 4 F L^2 / (nu pi^3 (2n+1)^3) sin(pi y (2n+1) / L) exp(-(2n+1)^2 pi^2 nu t / L^2)

    Args:
        y: Heights [m] (array).
        t: Time since the start from rest [s].
        force: Body force per unit mass F [m/s^2].
        nu: Kinematic viscosity [m^2/s].
        length: Plate spacing L [m].
        terms: Series terms kept (the n-th decays as (2n+1)^-3).
    """
    y = np.asarray(y, dtype=np.float64)
    v = force / (2 * nu) * y * (length - y)
    for n in range(terms):
        k = 2 * n + 1
        v -= (
            4
            * force
            * length**2
            / (nu * math.pi**3 * k**3)
            * np.sin(math.pi * y * k / length)
            * np.exp(-(k**2) * math.pi**2 * nu * t / length**2)
        )
    return v
