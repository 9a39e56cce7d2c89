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


def run_cli(*args, timeout=300, cwd=None):
    """``python -m warp_sph ARGS`` in a subprocess, as a user runs it; returns the CompletedProcess (text)."""
    return subprocess.run(
        [sys.executable, "-m", "warp_sph", *map(str, args)],
        capture_output=True,
        text=True,
        env=CLI_ENV,
        cwd=cwd,
        timeout=timeout,
    )


@pytest.fixture(params=DEVICES)
def device(request):
    """A Warp device name: ``cpu``, plus ``cuda:0`` when a GPU is present."""
    return request.param
