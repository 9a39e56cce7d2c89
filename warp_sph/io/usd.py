"""USD stage of a run: the fluid as a time-sampled ``UsdGeom.Points`` prim, the boundary as a static one.

Time code = frame index, ``timeCodesPerSecond`` = frames per simulated second, ``metersPerUnit`` = 1, up
axis against gravity (Y or Z; USD knows no X-up). Primvars ``density`` [kg/m^3] and ``pressure`` [Pa] are
vertex-interpolated and time-sampled with the points; ``widths`` are the particle spacing.
"""

import os
import pathlib

import numpy as np


def _vec3(a):
    a = np.asarray(a, dtype=np.float32)
    if a.shape[1] < 3:
        a = np.concatenate([a, np.zeros((len(a), 3 - a.shape[1]), np.float32)], axis=1)
    return a


class UsdStage:
    """Writes frames to one USD stage (``NAME.usdc``), saved when closed.

    Args:
        directory: Output directory.
        name: Base name of the stage file.
        fps: Frames per simulated second (the stage's time codes per second).
        up_axis: 1 for Y-up, 2 for Z-up.
        width: Point width [m] (the particle spacing).
    """

    def __init__(self, directory, name: str, fps: float, up_axis: int, width: float, resume: bool = False):
        from pxr import Sdf, Usd, UsdGeom, Vt  # imported here so runs without USD output never load pxr

        self._Sdf, self._UsdGeom, self._Vt = Sdf, UsdGeom, Vt
        self.path = pathlib.Path(directory) / f"{name}.usdc"
        self._tmp = self.path.with_name(self.path.name + ".tmp.usdc")
        self.last = -1
        if resume and self.path.exists():
            # Continue an interrupted run: frames already in the saved stage are kept (and rewritten alike).
            self.stage = Usd.Stage.Open(str(self.path))
            self.last = int(self.stage.GetEndTimeCode())
        else:
            self.stage = Usd.Stage.CreateInMemory()
        self.stage.SetTimeCodesPerSecond(float(fps))
        self.stage.SetFramesPerSecond(float(fps))
        self.stage.SetStartTimeCode(0.0)
        self.stage.SetEndTimeCode(0.0)
        UsdGeom.SetStageMetersPerUnit(self.stage, 1.0)
        UsdGeom.SetStageUpAxis(self.stage, UsdGeom.Tokens.z if up_axis == 2 else UsdGeom.Tokens.y)
        world = UsdGeom.Xform.Define(self.stage, "/World")
        self.stage.SetDefaultPrim(world.GetPrim())
        self.fluid = UsdGeom.Points.Define(self.stage, "/World/Fluid")
        self.width = float(width)
        api = UsdGeom.PrimvarsAPI(self.fluid)
        self._density = api.CreatePrimvar("density", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
        self._pressure = api.CreatePrimvar("pressure", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)

    def write_boundary(self, points: np.ndarray):
        """Adds the boundary particles as a static Points prim."""
        b = self._UsdGeom.Points.Define(self.stage, "/World/Boundary")
        b.CreatePointsAttr(self._Vt.Vec3fArray.FromNumpy(_vec3(points)))
        b.CreateWidthsAttr(self._Vt.FloatArray.FromNumpy(np.full(len(points), self.width, np.float32)))

    def write_frame(self, index: int, points, velocity, density, pressure):
        """Time-samples frame ``index``."""
        t = float(index)
        n = len(points)
        self.fluid.GetPointsAttr().Set(self._Vt.Vec3fArray.FromNumpy(_vec3(points)), t)
        self.fluid.GetVelocitiesAttr().Set(self._Vt.Vec3fArray.FromNumpy(_vec3(velocity)), t)
        self.fluid.GetWidthsAttr().Set(self._Vt.FloatArray.FromNumpy(np.full(n, self.width, np.float32)))
        self._density.Set(self._Vt.FloatArray.FromNumpy(np.asarray(density, np.float32)), t)
        self._pressure.Set(self._Vt.FloatArray.FromNumpy(np.asarray(pressure, np.float32)), t)
        self.last = max(self.last, index)
        self.stage.SetEndTimeCode(float(max(self.last, 0)))

    def save(self):
        """Saves the stage as it is now (at checkpoints), through a temporary file and a rename."""
        self.close()

    def close(self):
        """Saves the stage through a temporary file and a rename."""
        self.stage.GetRootLayer().Export(str(self._tmp))
        os.replace(self._tmp, self.path)
