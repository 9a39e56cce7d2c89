"""VTK's own messages kept off the terminal: warp_sph reports a bad mesh or a render problem in its own words.

VTK writes through three channels: its logger (``WARN| bad X server connection`` when rendering off screen
without a display, in colour), its output window (errors of readers), which pyvista forwards to Python's root
logger (``ERROR:root:STLReader error ...``), and pyvista's Python warnings. All three are silenced inside
:func:`quiet_vtk` and restored after it.
"""

import contextlib
import logging
import warnings


@contextlib.contextmanager
def quiet_vtk():
    """A context in which VTK and pyvista print nothing; errors still raise."""
    import pyvista as pv
    from vtkmodules.vtkCommonCore import vtkObject

    shown = vtkObject.GetGlobalWarningDisplay()
    previous = logging.root.manager.disable
    vtkObject.GlobalWarningDisplayOff()
    logging.disable(logging.CRITICAL)
    try:
        with pv.vtk_verbosity("off"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        logging.disable(previous)
        vtkObject.SetGlobalWarningDisplay(shown)
