"""Checkpoints: the full solver state of a run, to continue it later bit for bit.

A checkpoint is ``DIR/checkpoints/checkpoint_NNNNNN.npz`` (NNNNNN = the frame just written) holding every
particle array as stored on the device (float32, in the solver's cell order, with the particle ids), the
simulated time, step count and next time step
(float64), and the validated scene as JSON, so ``--resume DIR`` needs nothing else.
"""

import io
import json
import pathlib

import numpy as np

from warp_sph.io.atomic import write_bytes_atomic

FOLDER = "checkpoints"


def save(sim, directory, frame: int) -> pathlib.Path | None:
    """Writes the state of ``sim`` after frame ``frame`` into ``directory/checkpoints`` (atomically); in a
    decomposed run every rank calls it and rank 0 writes (the others get None)."""
    folder = pathlib.Path(directory) / FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    scene = sim.scene.to_dict()
    meta = {
        "scene": {k: v for k, v in scene.items() if k not in ("base_dir", "source")},
        "base_dir": str(sim.scene.base_dir),
        "source": sim.scene.source,
        "frame": int(frame),
        "steps": int(sim.steps),
        "wall_time": float(sim.wall_time),
        "max_speed": float(sim.max_speed),
        "checkpoint_every": sim.checkpoint_every,  # frames; a resumed run goes on checkpointing as often
    }
    arrays, meta["n_active"] = sim.checkpoint_arrays()  # a decomposed run gathers every rank's particles
    if not sim.is_root:
        return None
    buf = io.BytesIO()
    np.savez(
        buf,
        **arrays,
        escaped=np.array(sim.escaped, dtype=np.float64).reshape(len(sim.escaped), 3 + 2 * sim.model.dimensions),
        clock=np.array([sim.time, sim.dt], dtype=np.float64),
        meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
    )
    path = folder / f"checkpoint_{frame:06d}.npz"
    write_bytes_atomic(path, buf.getvalue())
    return path


def latest(directory) -> pathlib.Path | None:
    """The newest checkpoint in an output directory, or None."""
    found = sorted((pathlib.Path(directory) / FOLDER).glob("checkpoint_*.npz"))
    return found[-1] if found else None


def load(path):
    """Reads a checkpoint: returns ``(meta, arrays)`` with the state's arrays (``x``, ``v``, ``rho``, ``ids``
    and, for the Verlet scheme, ``v_prev``, ``rho_prev``), ``clock`` = [time, dt] and ``escaped`` (one row per
    removed particle: time, id, x, v, rho)."""
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k != "meta"}
        meta = json.loads(bytes(z["meta"]).decode())
    return meta, arrays
