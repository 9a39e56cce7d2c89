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
def take_ids(
    src: wp.array(dtype=Any),
    row: wp.array(dtype=int),
    pid: wp.array(dtype=int),
    dst: wp.array(dtype=Any),
    missing_out: wp.array(dtype=int),
):
    """dst[k] = src[row[pid[k]]]: the rows of particle ids ``pid`` through the id -> row map ``row``; an id
    not held (row -1) is counted in ``missing_out[0]`` and its ``dst`` row left as it was."""
    k = wp.tid()
    r = row[pid[k]]
    if r < 0:
        wp.atomic_add(missing_out, 0, 1)
    else:
        dst[k] = src[r]


@wp.kernel
def put_ids(
    src: wp.array(dtype=Any),
    row: wp.array(dtype=int),
    pid: wp.array(dtype=int),
    dst: wp.array(dtype=Any),
    missing_out: wp.array(dtype=int),
):
    """dst[row[pid[k]]] = src[k], the reverse of :func:`take_ids`; an id not held is counted in ``missing_out[0]``."""
    k = wp.tid()
    r = row[pid[k]]
    if r < 0:
        wp.atomic_add(missing_out, 0, 1)
    else:
        dst[r] = src[k]
