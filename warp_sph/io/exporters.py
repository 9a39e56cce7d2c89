"""The exporter interface: what every output format implements, and what it is told about the run.

An exporter is registered by name in :mod:`warp_sph.registry` (``output.formats``); the
:class:`~warp_sph.io.output.OutputWriter` opens each one the scene names with a :class:`RunInfo` and hands it
every frame as ``write_frame(time, fields)``.
"""

import abc
import pathlib
from dataclasses import dataclass, field


@dataclass
class RunInfo:
    """What an exporter knows of a run when it opens.

    Attributes:
        name: Base name of the output files (the scene's name).
        fps: Frames per simulated second [1/s].
        dimensions: 2 or 3.
        up_axis: Index of the axis against gravity.
        dp: Particle spacing [m] (the point width).
        speed_scale: Speed shown as the top of a colour scale [m/s] (c0 / 10, the largest speed the sound
            speed resolves).
        boundary: The boundary particles' fields (same names as frames'), written once.
        first_frame: Index of the first frame this writer will write (0, or the one after a resumed frame).
        resume: True when continuing a run already in the directory.
    """

    name: str
    fps: float
    dimensions: int
    up_axis: int
    dp: float
    speed_scale: float
    boundary: dict = field(default_factory=dict)
    first_frame: int = 0
    resume: bool = False


class Exporter(abc.ABC):
    """One output format, streaming a run's frames into ``directory``.

    Frames are numbered from ``info.first_frame`` in the order they are written. Fields are NumPy arrays
    named ``position`` (n, d) [m], ``velocity`` (n, d) [m/s], ``density`` (n,) [kg/m^3] and ``pressure``
    (n,) [Pa]; an exporter writes those it knows and may ignore the others. When walls move, ``boundary`` holds
    the boundary particles' fields (a dict with the same names).

    Args:
        directory: Output directory (it exists).
        info: The run.
    """

    def __init__(self, directory: pathlib.Path, info: RunInfo):
        self.directory = pathlib.Path(directory)
        self.info = info
        self.frame = info.first_frame

    @abc.abstractmethod
    def write_frame(self, time: float, fields: dict) -> None:
        """Writes the next frame, at simulated ``time`` [s], and advances :attr:`frame`."""

    def save(self) -> None:  # noqa: B027 - optional: formats that write whole frames need nothing here
        """Makes everything written so far readable on disk (before a checkpoint)."""

    def close(self, summary: dict) -> None:  # noqa: B027 - optional, as save
        """Finishes the output; ``summary`` is the run's ``run.json`` content."""
