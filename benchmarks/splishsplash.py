"""SPlisHSPlasH's DFSPH as a baseline measured in the same run (``time_to_solution.py --splishsplash``).

Runs SPlisHSPlasH's own dam break (``DamBreakModel.json`` from the ``pysplishsplash`` wheel: a 1 m cube of water in
a 4 x 3 x 1.5 m box, volume-map walls, its cubic spline with support 2 dp, XSPH-type viscosity 0.01) headless on
one OpenMP thread, at a chosen particle radius, to a chosen simulated time, in a subprocess, and reads its own
timers: the sum of its steps' wall times (setup and the volume map's construction left out), the simulated time,
the fluid particle count, its mean dt and DFSPH iterations.

    pip install pysplishsplash
"""

import ctypes.util
import json
import os
import pathlib
import re
import subprocess
import sys
import tempfile

# Run in the subprocess: SPlisHSPlasH's simulator without its GUI.
_RUNNER = """
import sys
import pysplishsplash as sph
base = sph.Exec.SimulatorBase()
base.init(["splash"] + sys.argv[1:], "warp_sph benchmark")
base.run()
"""


def available() -> bool:
    import importlib.util

    return importlib.util.find_spec("pysplishsplash") is not None


def _scene_dir() -> pathlib.Path:
    # The wheel installs its scenes and models beside the interpreter (its own simulator script looks there).
    return pathlib.Path(sys.executable).parent / "data"


def _env() -> dict:
    env = dict(os.environ, OMP_NUM_THREADS="1")
    # The wheel bundles its own libGLdispatch but loads the system's libGL.so.1; where the system's libGLX then
    # initialises against the bundled copy, the import crashes (seen on this project's CPU machines). Loading the
    # system's libGLdispatch first makes both use that one.
    system = ctypes.util.find_library("GLdispatch")
    if system:
        env["LD_PRELOAD"] = " ".join(filter(None, [env.get("LD_PRELOAD", ""), system]))
    return env


def _number(text: str, label: str) -> float:
    m = re.search(re.escape(label) + r":\s*([-+0-9.eE]+)", text)
    if m is None:
        raise RuntimeError(f"SPlisHSPlasH printed no '{label}'; its output ended with:\n{text[-2000:]}")
    return float(m.group(1))


def run(particle_radius: float, t_end: float, timeout: float = 3600.0) -> dict:
    """SPlisHSPlasH's DamBreakModel at ``particle_radius`` [m] (spacing 2 r) to ``t_end`` [s] on one thread."""
    data = _scene_dir()
    scene = json.loads((data / "Scenes" / "DamBreakModel.json").read_text())
    scene["Configuration"]["particleRadius"] = particle_radius
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        (tmp / "Scenes").mkdir()
        (tmp / "models").symlink_to(data / "models")  # the scene names its box as ../models/UnitBox.obj
        path = tmp / "Scenes" / "DamBreak.json"
        path.write_text(json.dumps(scene))
        cmd = [sys.executable, "-c", _RUNNER, "--no-gui", "--no-initial-pause", "--no-cache"]
        cmd += ["--stopAt", f"{t_end:g}", "--output-dir", str(tmp / "out"), str(path)]
        done = subprocess.run(cmd, env=_env(), capture_output=True, text=True, timeout=timeout)
    text = done.stdout + done.stderr
    if done.returncode != 0:
        raise RuntimeError(f"SPlisHSPlasH exited with {done.returncode}; its output ended with:\n{text[-2000:]}")
    fluid = int(_number(text, "Number of fluid particles"))
    wall = 1e-3 * _number(text, "Time sum: SimStep")
    simulated = _number(text, "Total number: Time step size")
    return {
        "case": "SPlisHSPlasH DamBreakModel",
        "scheme": f"SPlisHSPlasH {_version(text)} DFSPH, one thread",
        "particle_radius": particle_radius,
        "fluid": fluid,
        "simulated_s": simulated,
        "mean_dt_s": _number(text, "Average number: Time step size"),
        "wall_s": wall,
        "wall_per_sim_s": wall / simulated,
        "ms_per_sim_s_per_fluid_particle": 1e3 * wall / simulated / fluid,
        "iterations": _number(text, "Average number: DFSPH - iterations"),
        "divergence_iterations": _number(text, "Average number: DFSPH - iterationsV"),
    }


def _version(text: str) -> str:
    m = re.search(r"SPlisHSPlasH version:\s*(\S+)", text)
    return m.group(1) if m else "?"


if __name__ == "__main__":
    print(run(float(sys.argv[1]), float(sys.argv[2])))
