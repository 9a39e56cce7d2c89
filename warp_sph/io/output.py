"""The output directory of a run: the frames of every chosen exporter, and ``run.json``."""

import json
import pathlib

from warp_sph import registry
from warp_sph.io.atomic import write_bytes_atomic
from warp_sph.io.exporters import RunInfo


def resolve_directory(scene, override=None) -> pathlib.Path:
    """The output directory: ``override`` or the scene's ``output.directory`` ({name} filled in), relative
    paths taken from the scene file's directory (``override`` from the current directory)."""
    if override is not None:
        return pathlib.Path(override).resolve()
    d = pathlib.Path(scene.output.directory.replace("{name}", scene.name))
    return d if d.is_absolute() else (scene.base_dir / d).resolve()


class OutputWriter:
    """Streams a run's frames to every exporter named in ``formats``.

    Args:
        directory: Output directory; created if missing.
        formats: Exporter names (keys of :data:`warp_sph.registry.EXPORTERS`).
        info: The run (:meth:`warp_sph.simulation.Simulation.run_info`).

    Attributes:
        frames: Frames in the directory's series so far (resumed ones included).
    """

    def __init__(self, directory, formats, info: RunInfo):
        unknown = [f for f in formats if f not in registry.EXPORTERS]
        if unknown:
            raise ValueError(f"unknown output format(s) {unknown} (valid: {', '.join(registry.EXPORTERS)})")
        self.directory = pathlib.Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.exporters = [registry.resolve(registry.EXPORTERS, f)(self.directory, info) for f in formats]
        self.frames = info.first_frame

    def write_frame(self, time: float, fields: dict):
        """Writes one frame at simulated ``time`` [s] with ``fields`` (see :class:`~warp_sph.io.exporters.Exporter`)."""
        for e in self.exporters:
            e.write_frame(time, fields)
        self.frames += 1

    def save(self):
        """Makes every exporter's output so far readable (called before a checkpoint)."""
        for e in self.exporters:
            e.save()

    def close(self, summary: dict):
        """Closes every exporter and writes ``run.json`` with ``summary`` and the frame count."""
        for e in self.exporters:
            e.close(summary)
        info = dict(summary, frames=self.frames)
        write_bytes_atomic(self.directory / "run.json", (json.dumps(info, indent=2) + "\n").encode())
