"""The output directory of a run: fluid frames in the chosen formats, the boundary once, and ``run.json``."""

import json
import pathlib

from warp_sph.io.atomic import write_bytes_atomic
from warp_sph.io.vtk import VtkSeries

FORMATS = ("vtk", "usd")


def resolve_directory(scene, override=None) -> pathlib.Path:
    """The output directory: ``override`` or the scene's ``output.directory`` ({name} filled in), relative
    paths taken from the scene file's directory (``override`` from the current directory)."""
    if override is not None:
        return pathlib.Path(override).resolve()
    d = pathlib.Path(scene.output.directory.replace("{name}", scene.name))
    return d if d.is_absolute() else (scene.base_dir / d).resolve()


class OutputWriter:
    """Writes the frames of a :class:`~warp_sph.simulation.Simulation` as they come.

    Args:
        sim: The simulation (for sizes, spacing, frame rate, up axis).
        directory: Output directory; created if missing.
        formats: Any of ``vtk`` and ``usd``.
        resume: Continue the series already in ``directory`` after frame ``sim.resumed_frame``.
    """

    def __init__(self, sim, directory, formats, resume: bool = False):
        unknown = set(formats) - set(FORMATS)
        if unknown:
            raise ValueError(f"unknown output format(s) {sorted(unknown)} (valid: {', '.join(FORMATS)})")
        self.directory = pathlib.Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        name = sim.scene.name
        self.vtk = VtkSeries(self.directory, name) if "vtk" in formats else None
        self.usd = None
        if "usd" in formats:
            from warp_sph.io.usd import UsdStage

            up = 2 if sim.model.up_axis == 2 else 1
            # Colour scale: c0 / 10, the largest speed the sound speed is chosen to resolve (Mach 0.1).
            self.usd = UsdStage(
                self.directory,
                name,
                sim.scene.output.fps,
                up,
                sim.model.dp,
                speed_scale=sim.model.c0 / 10.0,
                resume=resume,
            )
        b = sim.boundary()
        if self.vtk:
            self.vtk.write_boundary(b["position"], {"density": b["density"], "pressure": b["pressure"]})
        if self.usd:
            self.usd.write_boundary(b["position"])
        self.frames = 0
        if resume and self.vtk:
            self.vtk.resume(sim.resumed_frame)
            self.frames = len(self.vtk.entries)
        elif resume:
            self.frames = sim.resumed_frame + 1

    def checkpoint(self, sim, frame: int):
        """Writes a checkpoint after ``frame`` and saves the USD stage so far."""
        from warp_sph import checkpoint

        checkpoint.save(sim, self.directory, frame)
        if self.usd:
            self.usd.save()

    def write_frame(self, sim, index: int):
        """Writes the fluid of ``sim`` as frame ``index`` (its simulated time goes into the series)."""
        f = sim.fluid()
        if self.vtk:
            self.vtk.write_frame(
                index,
                sim.time,
                f["position"],
                {"velocity": f["velocity"], "density": f["density"], "pressure": f["pressure"]},
            )
        if self.usd:
            self.usd.write_frame(index, f["position"], f["velocity"], f["density"], f["pressure"])
        self.frames += 1

    def close(self, summary: dict):
        """Saves the USD stage and writes ``run.json`` with ``summary`` and the frame count."""
        if self.usd:
            self.usd.close()
        info = dict(summary, frames=self.frames)
        write_bytes_atomic(self.directory / "run.json", (json.dumps(info, indent=2) + "\n").encode())
