"""USD output of a run, streamed to disk: one small root stage plus one layer per frame (value clips).

``NAME.usda`` holds the stage metadata (time codes per second = frames per simulated second, time range,
``metersPerUnit`` = 1, up axis against gravity: Y or Z, since USD knows no X-up); the boundary particles as a
``UsdGeom.Points`` prim ``/World/Boundary``, static, or, when walls move, with ``points`` from the value clips
``NAME_frames/walls.NNNNNN.usdc`` (one per frame); and ``/World/Fluid``, a Points prim whose time samples come
from the template value clips ``NAME_frames/fluid.NNNNNN.usdc``: frame k's layer holds ``points``,
``velocities``, ``widths`` (the particle spacing), ``primvars:displayColor`` (speed, on a fixed scale) and the
vertex primvars ``density`` [kg/m^3] and ``pressure`` [Pa] at time code k. Manifest layers declare the clipped
attributes, so opening the stage reads only the clip it shows; memory does not grow with the frame count,
and a stage of thousands of frames opens at once.
"""

import os
import pathlib

import numpy as np

from warp_sph.io.exporters import Exporter, RunInfo

# Viridis at 5 stops (matplotlib's colour map, sampled), for displayColor by speed.
_VIRIDIS = np.array(
    [[0.267, 0.005, 0.329], [0.229, 0.322, 0.546], [0.128, 0.567, 0.551], [0.369, 0.789, 0.383], [0.993, 0.906, 0.144]],
    dtype=np.float32,
)
_CLIPPED = (
    ("points", "Point3fArray"),
    ("velocities", "Vector3fArray"),
    ("widths", "FloatArray"),
    ("primvars:displayColor", "Color3fArray"),
    ("primvars:density", "FloatArray"),
    ("primvars:pressure", "FloatArray"),
)


def _vec3(a):
    a = np.asarray(a, dtype=np.float32)
    if a.shape[1] < 3:
        a = np.concatenate([a, np.zeros((len(a), 3 - a.shape[1]), np.float32)], axis=1)
    return np.ascontiguousarray(a)


def speed_colors(velocity, scale: float) -> np.ndarray:
    """Viridis colours (n, 3) of |velocity| / scale clipped to [0, 1]."""
    s = np.clip(np.linalg.norm(np.asarray(velocity, np.float32), axis=1) / max(scale, 1e-30), 0.0, 1.0)
    x = s * (len(_VIRIDIS) - 1)
    k = np.minimum(x.astype(np.int64), len(_VIRIDIS) - 2)
    f = (x - k)[:, None]
    return ((1.0 - f) * _VIRIDIS[k] + f * _VIRIDIS[k + 1]).astype(np.float32)


class UsdStage:
    """Streams frames to ``NAME.usda`` + ``NAME_frames/``.

    Args:
        directory: Output directory.
        name: Base name of the stage file.
        fps: Frames per simulated second (the stage's time codes per second).
        up_axis: 1 for Y-up, 2 for Z-up.
        width: Point width [m] (the particle spacing).
        speed_scale: Speed shown as the top colour of displayColor [m/s].
        keep: Continuing a run: the last frame already written to keep; later frame layers (those of the run
            beyond the checkpoint it resumes from) are removed, as the VTK series drops them, so both list the same
            frames. None starts afresh (the root is rewritten either way).
    """

    def __init__(
        self,
        directory,
        name: str,
        fps: float,
        up_axis: int,
        width: float,
        speed_scale: float = 1.0,
        keep: int | None = None,
    ):
        from pxr import Sdf, Usd, UsdGeom, Vt  # imported here so runs without USD output never load pxr

        self._Sdf, self._Usd, self._UsdGeom, self._Vt = Sdf, Usd, UsdGeom, Vt
        self.directory = pathlib.Path(directory)
        self.name = name
        self.path = self.directory / f"{name}.usda"
        self.frames_dir = self.directory / f"{name}_frames"
        self.frames_dir.mkdir(parents=True, exist_ok=True)
        self.width = float(width)
        self.speed_scale = float(speed_scale)
        self.last = -1
        if keep is not None:
            for layer in [*self.frames_dir.glob("fluid.*.usdc"), *self.frames_dir.glob("walls.*.usdc")]:
                if int(layer.name.split(".")[1]) > keep:
                    layer.unlink()
            self.last = keep
        self._write_manifest()
        stage = Usd.Stage.CreateInMemory()
        stage.SetTimeCodesPerSecond(float(fps))
        stage.SetFramesPerSecond(float(fps))
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if up_axis == 2 else UsdGeom.Tokens.y)
        world = UsdGeom.Xform.Define(stage, "/World")
        stage.SetDefaultPrim(world.GetPrim())
        fluid = UsdGeom.Points.Define(stage, "/World/Fluid")
        # Declare the clipped attributes here (clips supply values, not definitions).
        fluid.CreatePointsAttr()
        fluid.CreateVelocitiesAttr()
        fluid.CreateWidthsAttr()
        api = UsdGeom.PrimvarsAPI(fluid)
        for attr, type_name in _CLIPPED:
            if attr.startswith("primvars:"):
                api.CreatePrimvar(attr[9:], getattr(Sdf.ValueTypeNames, type_name), UsdGeom.Tokens.vertex)
        self._clips = Usd.ClipsAPI(fluid.GetPrim())
        self._clips.SetClipTemplateAssetPath(f"./{self.frames_dir.name}/fluid.######.usdc")
        self._clips.SetClipPrimPath("/World/Fluid")
        self._clips.SetClipTemplateStride(1.0)
        self._clips.SetClipTemplateStartTime(0.0)
        self._clips.SetClipManifestAssetPath(f"./{self.frames_dir.name}/manifest.usda")
        self.stage = stage
        self._wall_clips = None  # set up by the first frame that carries moving walls

    def _write_manifest(self):
        layer = self._Sdf.Layer.CreateAnonymous(".usda")
        prim = self._Sdf.CreatePrimInLayer(layer, "/World/Fluid")
        prim.specifier = self._Sdf.SpecifierOver
        for attr, type_name in _CLIPPED:
            spec = self._Sdf.AttributeSpec(prim, attr, getattr(self._Sdf.ValueTypeNames, type_name))
            if attr.startswith("primvars:"):
                spec.SetInfo("interpolation", "vertex")
        self._export(layer, self.frames_dir / "manifest.usda")
        walls = self._Sdf.Layer.CreateAnonymous(".usda")
        prim = self._Sdf.CreatePrimInLayer(walls, "/World/Boundary")
        prim.specifier = self._Sdf.SpecifierOver
        self._Sdf.AttributeSpec(prim, "points", self._Sdf.ValueTypeNames.Point3fArray)
        self._export(walls, self.frames_dir / "walls_manifest.usda")

    def _clip_walls(self):
        """Makes the boundary's points come from the per-frame wall layers (walls that move)."""
        prim = self.stage.GetPrimAtPath("/World/Boundary")
        prim.GetAttribute("points").ClearDefault()  # a default in the root layer would win over the clips
        clips = self._Usd.ClipsAPI(prim)
        clips.SetClipTemplateAssetPath(f"./{self.frames_dir.name}/walls.######.usdc")
        clips.SetClipPrimPath("/World/Boundary")
        clips.SetClipTemplateStride(1.0)
        clips.SetClipTemplateStartTime(0.0)
        clips.SetClipManifestAssetPath(f"./{self.frames_dir.name}/walls_manifest.usda")
        self._wall_clips = clips

    @staticmethod
    def _export(layer, path: pathlib.Path):
        tmp = path.with_name(path.stem + ".tmp" + path.suffix)
        layer.Export(str(tmp))
        os.replace(tmp, path)

    def write_boundary(self, points: np.ndarray):
        """Adds the boundary particles as a static Points prim."""
        b = self._UsdGeom.Points.Define(self.stage, "/World/Boundary")
        b.CreatePointsAttr(self._Vt.Vec3fArray.FromNumpy(_vec3(points)))
        b.CreateWidthsAttr(self._Vt.FloatArray.FromNumpy(np.full(len(points), self.width, np.float32)))
        b.CreateDisplayColorAttr(self._Vt.Vec3fArray([(0.6, 0.6, 0.6)]))
        b.CreateDisplayOpacityAttr(self._Vt.FloatArray([0.25]))

    def write_frame(self, index: int, points, velocity, density, pressure, walls=None):
        """Writes frame ``index`` as its own layer (and, with ``walls``, the boundary particles' positions as
        another), then points the root stage at it."""
        Vt, Sdf = self._Vt, self._Sdf
        t = float(index)
        if walls is not None:
            if self._wall_clips is None:
                self._clip_walls()
            layer = Sdf.Layer.CreateAnonymous(".usdc")
            wall_stage = self._Usd.Stage.Open(layer)
            b = self._UsdGeom.Points.Define(wall_stage, "/World/Boundary")
            b.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(_vec3(walls)), t)
            self._export(layer, self.frames_dir / f"walls.{index:06d}.usdc")
        n = len(points)
        layer = Sdf.Layer.CreateAnonymous(".usdc")
        stage = self._Usd.Stage.Open(layer)
        pts = self._UsdGeom.Points.Define(stage, "/World/Fluid")
        pts.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(_vec3(points)), t)
        pts.GetVelocitiesAttr().Set(Vt.Vec3fArray.FromNumpy(_vec3(velocity)), t)
        pts.GetWidthsAttr().Set(Vt.FloatArray.FromNumpy(np.full(n, self.width, np.float32)), t)
        api = self._UsdGeom.PrimvarsAPI(pts)
        vertex = self._UsdGeom.Tokens.vertex
        color = api.CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray, vertex)
        color.Set(Vt.Vec3fArray.FromNumpy(speed_colors(velocity, self.speed_scale)), t)
        api.CreatePrimvar("density", Sdf.ValueTypeNames.FloatArray, vertex).Set(
            Vt.FloatArray.FromNumpy(np.asarray(density, np.float32)), t
        )
        api.CreatePrimvar("pressure", Sdf.ValueTypeNames.FloatArray, vertex).Set(
            Vt.FloatArray.FromNumpy(np.asarray(pressure, np.float32)), t
        )
        self._export(layer, self.frames_dir / f"fluid.{index:06d}.usdc")
        self.last = max(self.last, index)
        self.save()

    def save(self):
        """Rewrites the small root layer for the frames written so far (atomically)."""
        end = float(max(self.last, 0))
        self._clips.SetClipTemplateEndTime(end)
        if self._wall_clips is not None:
            self._wall_clips.SetClipTemplateEndTime(end)
        self.stage.SetStartTimeCode(0.0)
        self.stage.SetEndTimeCode(end)
        self._export(self.stage.GetRootLayer(), self.path)

    def close(self):
        """Writes the root layer a last time."""
        self.save()


class UsdExporter(Exporter):
    """``output.formats: [usd]``: the streamed stage ``NAME.usda`` (see the module docstring)."""

    def __init__(self, directory, info: RunInfo):
        super().__init__(directory, info)
        up = 2 if info.up_axis == 2 else 1
        self.stage = UsdStage(
            self.directory,
            info.name,
            info.fps,
            up,
            info.dp,
            speed_scale=info.speed_scale,
            keep=info.first_frame - 1 if info.resume else None,
        )
        self.stage.write_boundary(info.boundary["position"])

    def write_frame(self, time: float, fields: dict):
        walls = fields.get("boundary")  # present when walls move
        self.stage.write_frame(
            self.frame,
            fields["position"],
            fields["velocity"],
            fields["density"],
            fields["pressure"],
            walls=walls["position"] if walls is not None else None,
        )
        self.frame += 1

    def save(self):
        self.stage.save()

    def close(self, summary: dict):
        self.stage.close()
