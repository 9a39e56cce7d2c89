"""VTK XML PolyData (``.vtp``, binary, zlib-compressed appended data) and ParaView ``.pvd`` series.

Written with NumPy and zlib only. Each particle is a vertex cell, so ParaView shows the points without a
glyph filter. Point arrays: ``velocity`` [m/s] (3 components, z = 0 in 2D), ``density`` [kg/m^3],
``pressure`` [Pa].
"""

import pathlib
import re
import zlib
from xml.sax.saxutils import quoteattr

import numpy as np

from warp_sph.io.atomic import write_bytes_atomic
from warp_sph.io.exporters import Exporter, RunInfo

_VTK_TYPES = {np.dtype(np.float32): "Float32", np.dtype(np.float64): "Float64", np.dtype(np.int64): "Int64"}


def _as3(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float32)
    if a.ndim == 2 and a.shape[1] < 3:
        a = np.concatenate([a, np.zeros((len(a), 3 - a.shape[1]), np.float32)], axis=1)
    return np.ascontiguousarray(a)


# Uncompressed bytes per compressed block (VTK's own writers use 32 KiB).
_BLOCK = 1 << 15


def _compressed(raw: bytes, level: int) -> bytes:
    """VTK's zlib layout: UInt64 header [blocks, block size, last block size, compressed sizes...] + blocks."""
    blocks = [zlib.compress(raw[k : k + _BLOCK], level) for k in range(0, len(raw), _BLOCK)]
    last = len(raw) - _BLOCK * (len(blocks) - 1) if blocks else 0
    header = np.array([len(blocks), _BLOCK, last] + [len(b) for b in blocks], dtype=np.uint64)
    return header.tobytes() + b"".join(blocks)


def vtp_bytes(points: np.ndarray, point_data: dict, compress: int = 1) -> bytes:
    """The bytes of a ``.vtp`` file with ``points`` (n, 2 or 3) and named point arrays (n,) or (n, k).

    ``compress``: zlib level 1-9, or 0 for raw (uncompressed) data.
    """
    points = _as3(points)
    n = len(points)
    arrays = []  # (xml attributes, data)
    offset = 0
    blocks = []

    def add(attrs, data):
        nonlocal offset
        data = np.ascontiguousarray(data)
        if compress:
            raw = _compressed(data.tobytes(), compress)
        else:
            raw = np.uint64(data.nbytes).tobytes() + data.tobytes()
        attrs = attrs + f' type="{_VTK_TYPES[data.dtype]}" format="appended" offset="{offset}"'
        offset += len(raw)
        blocks.append(raw)
        return f"<DataArray{attrs}/>"

    pd = []
    for name, value in point_data.items():
        value = np.asarray(value)
        if value.ndim == 2:
            value = _as3(value) if value.shape[1] <= 3 else value.astype(np.float32)
            comps = value.shape[1]
        else:
            value = value.astype(np.float32)
            comps = 1
        pd.append(add(f' Name={quoteattr(name)} NumberOfComponents="{comps}"', value))
    arrays.append(pd)
    pts = add(' Name="Points" NumberOfComponents="3"', points)
    conn = add(' Name="connectivity"', np.arange(n, dtype=np.int64))
    offs = add(' Name="offsets"', np.arange(1, n + 1, dtype=np.int64))
    header = (
        '<?xml version="1.0"?>\n'
        '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64"'
        + (' compressor="vtkZLibDataCompressor"' if compress else "")
        + ">\n<PolyData>\n"
        f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="0">\n'
        "<PointData>\n" + "\n".join(pd) + "\n</PointData>\n"
        f"<Points>\n{pts}\n</Points>\n"
        f"<Verts>\n{conn}\n{offs}\n</Verts>\n"
        "</Piece>\n</PolyData>\n"
        '<AppendedData encoding="raw">\n_'
    )
    return header.encode("ascii") + b"".join(blocks) + b"\n</AppendedData>\n</VTKFile>\n"


class VtkSeries:
    """Streams fluid frames as ``.vtp`` files and keeps a ``.pvd`` index of them.

    Each frame is complete on disk before the index names it, so a run that stops leaves a readable series.

    Args:
        directory: Output directory.
        name: Base name: ``NAME.pvd``, ``NAME_000000.vtp``, ``NAME_boundary.vtp``.
    """

    def __init__(self, directory, name: str):
        self.directory = pathlib.Path(directory)
        self.name = name
        self.entries = []  # (time, file name)
        self.pvd_path = self.directory / f"{name}.pvd"

    def resume(self, last_frame: int):
        """Takes over an existing ``.pvd`` index, keeping the frames up to ``last_frame``; later frames (of the
        run beyond the checkpoint it resumes from) are removed, so that the index lists every frame on disk."""
        import xml.etree.ElementTree as ET

        for old in self.directory.glob(f"{self.name}_*.vtp"):
            index = re.fullmatch(rf"{re.escape(self.name)}_(\d+)", old.stem)
            if index and int(index.group(1)) > last_frame:
                old.unlink()
        if not self.pvd_path.exists():
            return
        for ds in ET.parse(self.pvd_path).getroot().findall("./Collection/DataSet"):
            fname = ds.get("file")
            index = int(fname.rsplit("_", 1)[1].split(".")[0])
            if index <= last_frame:
                self.entries.append((float(ds.get("timestep")), fname))
        self._write_index()

    def write_boundary(self, points: np.ndarray, point_data: dict):
        """Writes the (static) boundary particles once."""
        write_bytes_atomic(self.directory / f"{self.name}_boundary.vtp", vtp_bytes(points, point_data))

    def write_frame(self, index: int, time: float, points: np.ndarray, point_data: dict):
        """Writes frame ``index`` at simulated ``time`` [s] and updates the ``.pvd`` index."""
        fname = f"{self.name}_{index:06d}.vtp"
        write_bytes_atomic(self.directory / fname, vtp_bytes(points, point_data))
        self.entries = [e for e in self.entries if e[1] != fname] + [(float(time), fname)]
        self._write_index()

    def _write_index(self):
        lines = [
            '<?xml version="1.0"?>',
            '<VTKFile type="Collection" version="1.0" byte_order="LittleEndian">',
            "<Collection>",
        ]
        for t, fname in self.entries:
            lines.append(f'<DataSet timestep="{t:.9g}" group="" part="0" file={quoteattr(fname)}/>')
        lines += ["</Collection>", "</VTKFile>", ""]
        write_bytes_atomic(self.pvd_path, "\n".join(lines).encode("ascii"))

    def close(self):
        """Nothing is buffered; kept for symmetry with the USD writer."""


class VtkExporter(Exporter):
    """``output.formats: [vtk]``: a ``.pvd`` series of ``.vtp`` frames plus ``NAME_boundary.vtp``; every field
    but ``position`` becomes a point array. When walls move, frames carry a ``boundary`` field (the boundary
    particles' fields) and it goes to a second series, ``NAME_walls.pvd``, frame for frame."""

    def __init__(self, directory, info: RunInfo):
        super().__init__(directory, info)
        self.series = VtkSeries(self.directory, info.name)
        b = info.boundary
        self.series.write_boundary(b["position"], {k: v for k, v in b.items() if k != "position"})
        self.walls = VtkSeries(self.directory, f"{info.name}_walls")
        if info.resume:
            self.series.resume(info.first_frame - 1)
            self.walls.resume(info.first_frame - 1)

    def write_frame(self, time: float, fields: dict):
        data = {k: v for k, v in fields.items() if k not in ("position", "boundary")}
        walls = fields.get("boundary")
        if walls is not None:
            extra = {k: v for k, v in walls.items() if k != "position"}
            self.walls.write_frame(self.frame, time, walls["position"], extra)
        self.series.write_frame(self.frame, time, fields["position"], data)
        self.frame += 1
