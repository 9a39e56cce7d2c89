"""Shared fixtures: every device-dependent test runs on ``cpu`` and, when present, ``cuda:0``."""

import pathlib

import pytest
import warp as wp

wp.config.quiet = True
wp.init()

DEVICES = ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])
REPO = pathlib.Path(__file__).resolve().parent.parent
DATA = pathlib.Path(__file__).resolve().parent / "data"


@pytest.fixture(params=DEVICES)
def device(request):
    """A Warp device name: ``cpu``, plus ``cuda:0`` when a GPU is present."""
    return request.param
