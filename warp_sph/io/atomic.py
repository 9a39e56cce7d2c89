"""Writing files so that a reader never sees half of one: write a temporary file, then rename it in place."""

import os
import pathlib


def write_bytes_atomic(path: pathlib.Path, data: bytes):
    """Writes ``data`` to ``path`` through ``path.tmp`` and a rename (atomic on POSIX and Windows)."""
    path = pathlib.Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
