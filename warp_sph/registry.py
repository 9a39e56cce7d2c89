"""Registries of the pluggable parts: time-stepping schemes (``solver.scheme``) and exporters
(``output.formats``).

Each maps a scene name to a class, or to ``"module:Class"`` imported on first use, so reading the names
(the schema, ``--help-scene``, the command line) never imports Warp or an exporter's library. The schema,
the command line and the writer all read these dicts, so a name registered here is valid everywhere.
"""

import importlib

SCHEMES = {"wcsph": "warp_sph.schemes.wcsph:Wcsph", "dfsph": "warp_sph.schemes.dfsph:Dfsph"}
EXPORTERS = {"vtk": "warp_sph.io.vtk:VtkExporter", "usd": "warp_sph.io.usd:UsdExporter"}


def register_scheme(name: str, cls) -> None:
    """Makes ``cls`` (a :class:`warp_sph.schemes.base.Scheme` subclass, or ``"module:Class"``) the scheme of
    ``solver.scheme: name``."""
    SCHEMES[name] = cls


def register_exporter(name: str, cls) -> None:
    """Makes ``cls`` (a :class:`warp_sph.io.exporters.Exporter` subclass, or ``"module:Class"``) the exporter
    of ``output.formats: [name]``."""
    EXPORTERS[name] = cls


def resolve(registry: dict, name: str):
    """The class registered under ``name`` (imported now if registered by path)."""
    target = registry[name]
    if isinstance(target, str):
        module, attr = target.split(":")
        target = getattr(importlib.import_module(module), attr)
        registry[name] = target
    return target
