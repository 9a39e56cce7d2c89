"""Shared fixtures: every device-dependent test runs on ``cpu`` and, when present, ``cuda:0``."""

import os
import pathlib
import subprocess
import sys

import pytest
import warp as wp

wp.config.quiet = True
wp.init()

DEVICES = ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])
REPO = pathlib.Path(__file__).resolve().parent.parent
SCENES = REPO / "scenes"
# Child processes print unbuffered, so progress lines reach a pipe as they happen.
CLI_ENV = dict(os.environ, PYTHONUNBUFFERED="1")


def run_cli(*args, timeout=300, cwd=None, env=None):
    """``python -m warp_sph ARGS`` in a subprocess, as a user runs it (``env``: variables to add); returns the
    CompletedProcess (text)."""
    return subprocess.run(
        [sys.executable, "-m", "warp_sph", *map(str, args)],
        capture_output=True,
        text=True,
        env=dict(CLI_ENV, **(env or {})),
        cwd=cwd,
        timeout=timeout,
    )


def main_cli(*args):
    """``warp_sph.cli.main(ARGS)`` in this process, its output captured: the command line's refusals without a
    process start each (about 1.5 s); returns a CompletedProcess like :func:`run_cli`'s. The subprocess path
    itself is tested once (``test_bad_scene_through_a_subprocess_prints_no_traceback``)."""
    import contextlib
    import io

    from warp_sph.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as stop:  # argparse's own refusals
            code = stop.code
    return subprocess.CompletedProcess(["warp_sph", *map(str, args)], code, out.getvalue(), err.getvalue())


@pytest.fixture(params=DEVICES)
def device(request):
    """A Warp device name: ``cpu``, plus ``cuda:0`` when a GPU is present."""
    return request.param
