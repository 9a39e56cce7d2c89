"""The two errors a user meets: a scene that cannot run, and a run that became unphysical.

They live here, below every other module, so that the scene reader, the geometry and the motions can raise them
without importing one another.
"""


class SceneError(ValueError):
    """An invalid scene. ``str(err)`` is one line: ``source: key.path: problem``."""

    def __init__(self, path: str, problem: str, source: str = "scene"):
        self.key_path = path
        self.problem = problem
        self.source = source
        super().__init__(f"{source}: {path}: {problem}" if path else f"{source}: {problem}")


class SimulationError(RuntimeError):
    """The run became unphysical (non-finite values, fluid leaving the domain, a collapsing time step)."""
