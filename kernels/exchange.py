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
