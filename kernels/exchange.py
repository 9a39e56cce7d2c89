"""Row selection for the halo exchange of a decomposed run (``warp_sph.parallel``): the rows a rank keeps or
sends are picked on the device, so only they cross to the host, not the whole state."""

from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def take_rows(src: wp.array(dtype=Any), rows: wp.array(dtype=int), dst: wp.array(dtype=Any)):
    """dst[k] = src[rows[k]] (any element type; ``dst`` must not overlap ``src``)."""
    k = wp.tid()
    dst[k] = src[rows[k]]


@wp.kernel
def put_rows(src: wp.array(dtype=Any), rows: wp.array(dtype=int), dst: wp.array(dtype=Any)):
    """dst[rows[k]] = src[k] (any element type; ``dst`` must not overlap ``src``)."""
    k = wp.tid()
    dst[rows[k]] = src[k]


@wp.kernel
def index_rows(ids: wp.array(dtype=int), row_out: wp.array(dtype=int)):
    """row_out[ids[k]] = k: the row each held particle id sits in (rows not written keep what they held)."""
    k = wp.tid()
    row_out[ids[k]] = k


@wp.kernel
def rows_of_ids(
    row: wp.array(dtype=int), pid: wp.array(dtype=int), rows_out: wp.array(dtype=int), missing_out: wp.array(dtype=int)
):
    """rows_out[k] = row[pid[k]]: the rows of particle ids ``pid`` through the id -> row map ``row`` (for
    :func:`take_rows` and :func:`put_rows`); an id not held (row -1) is counted in ``missing_out[0]``."""
    k = wp.tid()
    r = row[pid[k]]
    rows_out[k] = r
    if r < 0:
        wp.atomic_add(missing_out, 0, 1)
