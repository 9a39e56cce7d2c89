"""The one declaration of every scene key: type, default, unit, range and a one-line description.

This table drives the loader (:mod:`warp_sph.scene`), its error messages and the ``--help-scene``
reference, so they cannot drift apart.
"""

from dataclasses import dataclass, field
from typing import Any

from warp_sph.registry import EXPORTERS, SCHEMES
from warp_sph.smoothing import DEFAULT_KERNEL, KERNELS

REQUIRED = object()


@dataclass(frozen=True)
class Key:
    """One scene key.

    Attributes:
        kind: ``float``, ``int``, ``bool``, ``str``, ``vector`` (``dimensions`` numbers), ``choice``,
            ``choices`` (a list of choices), ``section`` (a mapping of keys), ``blocks`` (a list of
            sections) or ``variants`` (a list of sections picked by their ``type``).
        doc: One-line description.
        default: Default value, or REQUIRED.
        unit: SI unit, for the reference and messages.
        low: Smallest allowed value (numbers), or None.
        high: Largest allowed value, or None.
        low_open: True if ``low`` itself is not allowed.
        choices: Allowed names for ``choice`` and ``choices`` (a registry dict is read live, so names
            registered later are valid too).
        auto: True if the string ``auto`` is accepted (the solver then derives the value).
        keys: Sub-keys of ``section`` and ``blocks``.
        variants: For ``variants``: type name -> sub-keys.
        min_items: Fewest list items for ``blocks``, ``variants`` and ``choices``.
        default_variant: For ``variants``: the type of an item that gives none (empty: ``type`` is required).
        scheme: The one ``solver.scheme`` the key belongs to (empty: every scheme); giving it to a scene of
            another scheme is an error.
    """

    kind: str
    doc: str
    default: Any = REQUIRED
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple = ()
    auto: bool = False
    keys: dict = field(default_factory=dict)
    variants: dict = field(default_factory=dict)
    min_items: int = 0
    default_variant: str = ""
    scheme: str = ""


KERNEL_NAMES = tuple(KERNELS)

# A mesh from a file, placed in the scene (3D scenes only).
_MESH = {
    "file": Key(
        "str",
        "mesh file: STL, OBJ, PLY (or VTK) through pyvista, or USD (.usd/.usda/.usdc); relative to the scene file",
    ),
    "prim": Key("str", "USD files: path of the UsdGeom.Mesh prim (empty: the file's only mesh)", default=""),
    "scale": Key(
        "float", "uniform scale applied first (e.g. 0.001 for a mesh in mm)", default=1.0, low=0.0, low_open=True
    ),
    "rotate": Key("vector", "rotation about x, then y, then z (fixed axes), after scaling", default=None, unit="deg"),
    "translate": Key("vector", "translation applied last", default=None, unit="m"),
}

MOTION = Key(
    "section",
    "prescribed rigid motion of the wall (its particles move with it; their velocity enters continuity, "
    "momentum, viscosity and the time step)",
    default=None,
    keys={
        "type": Key(
            "choice",
            "translate (constant velocity), sinusoid (displacement amplitude (sin(2 pi t' / period + phase) - "
            "sin(phase)) along axis, t' = t - start), "
            "rotate (constant angular velocity about centre) or table (displacement from a CSV file)",
            choices=("translate", "sinusoid", "rotate", "table"),
        ),
        "velocity": Key("vector", "translate: the wall's velocity", default=None, unit="m/s"),
        "axis": Key("vector", "sinusoid: direction of motion; rotate (3D): rotation axis", default=None),
        "amplitude": Key("float", "sinusoid: amplitude (half the stroke)", default=0.0, unit="m", low=0.0),
        "period": Key("float", "sinusoid: period", default=1.0, unit="s", low=0.0, low_open=True),
        "phase": Key("float", "sinusoid: phase at t = start", default=0.0, unit="deg"),
        "centre": Key("vector", "rotate: centre of rotation", default=None, unit="m"),
        "angular_velocity": Key(
            "float", "rotate: angular velocity (right-handed about axis; z in 2D)", default=0.0, unit="deg/s"
        ),
        "file": Key(
            "str",
            "table: CSV of time [s] and displacement [m] per axis (header line optional), interpolated linearly "
            "and held after its last row; relative to the scene file",
            default="",
        ),
        "start": Key("float", "time the motion begins (the wall rests before)", default=0.0, unit="s", low=0.0),
    },
)

_BOUNDARY_COMMON = {
    "name": Key("str", "the body's name, for force probes (default: boundary_K, K its index)", default=""),
    "motion": MOTION,
    "min": Key("vector", "lower corner of the inside (tank) or of the solid (box)", unit="m"),
    "max": Key("vector", "upper corner of the inside (tank) or of the solid (box)", unit="m"),
    "layers": Key(
        "int", "layers of boundary particles; auto covers the kernel support", default="auto", low=1, high=20, auto=True
    ),
}

SCENE = Key(
    "section",
    "a warp_sph scene",
    keys={
        "name": Key("str", "name of the case, used in output file names (empty: the scene file's name)", default=""),
        "dimensions": Key("choice", "number of space dimensions", choices=(2, 3)),
        "particle_spacing": Key("float", "initial particle spacing dp", unit="m", low=0.0, low_open=True),
        "domain": Key(
            "section",
            "box the fluid must stay inside; a fluid particle leaving it is removed and counted "
            "(stop.escaped_fraction)",
            keys={
                "min": Key("vector", "lower corner", unit="m"),
                "max": Key("vector", "upper corner", unit="m"),
            },
        ),
        "periodic": Key(
            "choices",
            "axes along which the domain repeats (its min/max are one period)",
            default=[],
            choices=("x", "y", "z"),
        ),
        "gravity": Key("vector", "gravitational acceleration", default=None, unit="m/s^2"),
        "body_force": Key(
            "vector",
            "another constant acceleration on the fluid, e.g. a pressure gradient / rho",
            default=None,
            unit="m/s^2",
        ),
        "material": Key(
            "section",
            "the fluid",
            default={},
            keys={
                "density": Key(
                    "float", "reference density rho0", default=1000.0, unit="kg/m^3", low=0.0, low_open=True
                ),
                "viscosity": Key("float", "kinematic viscosity nu", default=1.0e-6, unit="m^2/s", low=0.0),
            },
        ),
        "solver": Key(
            "section",
            "numerical method",
            default={},
            keys={
                "scheme": Key("choice", "time-stepping scheme", default="wcsph", choices=SCHEMES),
                "kernel": Key("choice", "smoothing kernel", default=DEFAULT_KERNEL, choices=KERNEL_NAMES),
                "smoothing_ratio": Key(
                    "float",
                    "h / dp; auto gives every kernel a support of about 2.6 dp (quintic 3 dp)",
                    default="auto",
                    low=0.5,
                    high=4.0,
                    auto=True,
                ),
                "sound_speed": Key(
                    "float",
                    "reference speed of sound c0; auto = 10 expected_max_speed (Mach 0.1)",
                    default="auto",
                    unit="m/s",
                    low=0.0,
                    low_open=True,
                    auto=True,
                    scheme="wcsph",
                ),
                "expected_max_speed": Key(
                    "float",
                    "fastest fluid speed the flow will reach, for the auto sound speed; auto = the largest of "
                    "the dam-break surge 2 sqrt(|g| H) (H the highest fluid column), free fall sqrt(2 |g| dz) "
                    "from the highest fluid to the domain's floor, and the initial |v0|",
                    default="auto",
                    unit="m/s",
                    low=0.0,
                    low_open=True,
                    auto=True,
                    scheme="wcsph",
                ),
                "density_diffusion": Key(
                    "float", "delta-SPH coefficient delta", default=0.1, low=0.0, high=1.0, scheme="wcsph"
                ),
                "density_diffusion_model": Key(
                    "choice",
                    "delta-SPH form: fourtakas (hydrostatic part removed), molteni (original) or none",
                    default="fourtakas",
                    choices=("fourtakas", "molteni", "none"),
                    scheme="wcsph",
                ),
                "artificial_viscosity": Key(
                    "float", "Monaghan artificial viscosity alpha", default=0.01, low=0.0, high=10.0, scheme="wcsph"
                ),
                "viscosity_model": Key(
                    "choice",
                    "artificial (Monaghan 1992) or laminar (Morris 1997, uses material.viscosity)",
                    default="artificial",
                    choices=("artificial", "laminar"),
                    scheme="wcsph",
                ),
                "boundary_model": Key(
                    "choice",
                    "boundary particles: dynamic (density by continuity, Crespo et al. 2007, as DualSPHysics), "
                    "adami (pressure and no-slip velocity extrapolated from the fluid, Adami et al. 2012; walls' "
                    "first layer half a spacing outside the wall face) or mdbc (modified dynamic boundary, English "
                    "et al. 2022: each wall particle's density interpolated, first-order corrected, at its ghost "
                    "node mirrored through the wall face, as DualSPHysics 5)",
                    default="dynamic",
                    choices=("dynamic", "adami", "mdbc"),
                    scheme="wcsph",
                ),
                "mdbc_slip": Key(
                    "choice",
                    "mdbc walls' velocity in the viscous terms: noslip (the ghost node's velocity mirrored about the "
                    "wall's, 2 v_wall - v_ghost) or freeslip (only its normal part mirrored: no shear)",
                    default="noslip",
                    choices=("noslip", "freeslip"),
                    scheme="wcsph",
                ),
                "wall_guard": Key(
                    "bool",
                    "no penetration: after each step no fluid particle closes on a wall particle to less than "
                    "1.06 sqrt(d) dp / 2 (0.75 dp in 2D, 0.92 dp in 3D), and its velocity towards the wall is "
                    "removed; it acts on splashes that reach a wall at speed without the pressure to be held off",
                    default=True,
                    scheme="wcsph",
                ),
                "density_model": Key(
                    "choice",
                    "continuity (with delta-SPH) or summation",
                    default="continuity",
                    choices=("continuity", "summation"),
                    scheme="wcsph",
                ),
                "background_pressure": Key(
                    "float",
                    "uniform pressure added in the momentum equation, against tensile instability where the flow's "
                    "own pressure goes negative (e.g. vortices); output pressures exclude it",
                    default=0.0,
                    unit="Pa",
                    low=0.0,
                    scheme="wcsph",
                ),
                "shifting": Key(
                    "float",
                    "particle shifting coefficient A (0: off): each step moves fluid particles by "
                    "-A h c0 dt grad C (delta+-SPH; dfsph, without a sound speed: -A h (cfl h) grad C, WCSPH's "
                    "shift at its acoustic step, and dt bounded so that a step shears the lattice by little), against "
                    "the clumping of tensile instability",
                    default=0.0,
                    low=0.0,
                    high=2.0,
                ),
                "cfl": Key(
                    "float",
                    "CFL number of the adaptive time step (wcsph: on the sound speed; dfsph: dt = cfl dp / max |v|)",
                    default=0.2,
                    low=0.0,
                    high=1.0,
                    low_open=True,
                ),
                "integrator": Key(
                    "choice",
                    "time integration: symplectic (2 force passes per step) or verlet (1 pass, as DualSPHysics)",
                    default="symplectic",
                    choices=("symplectic", "verlet"),
                    scheme="wcsph",
                ),
                "dt_max": Key(
                    "float",
                    "largest time step (dfsph)",
                    default=0.005,
                    unit="s",
                    low=0.0,
                    low_open=True,
                    scheme="dfsph",
                ),
                "density_tolerance": Key(
                    "float",
                    "dfsph density solver: iterate until the mean compression (rho* - rho0) / rho0 is at most this "
                    "(at least 2 iterations)",
                    default=0.0005,
                    low=0.0,
                    low_open=True,
                    high=0.1,
                    scheme="dfsph",
                ),
                "divergence_tolerance": Key(
                    "float",
                    "dfsph divergence solver: iterate until the mean dt drho/dt / rho0 is at most this",
                    default=0.001,
                    low=0.0,
                    low_open=True,
                    high=0.1,
                    scheme="dfsph",
                ),
                "max_iterations": Key(
                    "int",
                    "dfsph: most iterations of each solver per step",
                    default=100,
                    low=2,
                    high=10000,
                    scheme="dfsph",
                ),
                "divergence_solver": Key(
                    "bool", "dfsph: make each step's velocity divergence-free", default=True, scheme="dfsph"
                ),
                "xsph": Key(
                    "float",
                    "dfsph: XSPH velocity smoothing coefficient (0: off); material.viscosity gives the laminar term",
                    default=0.0,
                    low=0.0,
                    high=1.0,
                    scheme="dfsph",
                ),
            },
        ),
        "fluid_blocks": Key(
            "variants",
            "fluid particles on a lattice of spacing dp: boxes (type box, the default) or the inside of a closed mesh "
            "(type mesh, 3D: the lattice of its bounding box clipped to the domain, round(L / dp) particles per axis)",
            min_items=1,
            default_variant="box",
            variants={
                "box": {
                    "min": Key("vector", "lower corner", unit="m"),
                    "max": Key("vector", "upper corner", unit="m"),
                    "velocity": Key("vector", "initial velocity", default=None, unit="m/s"),
                    "velocity_field": Key(
                        "section",
                        "an initial velocity field added to velocity (and its pressure, for taylor_green)",
                        default=None,
                        keys={
                            "type": Key("choice", "the field", choices=("taylor_green",)),
                            "amplitude": Key("float", "velocity amplitude U", default=1.0, unit="m/s", low=0.0),
                            "wavelength": Key(
                                "float",
                                "period L of the field along each axis",
                                default=1.0,
                                unit="m",
                                low=0.0,
                                low_open=True,
                            ),
                        },
                    ),
                },
                "mesh": {
                    **_MESH,
                    "velocity": Key("vector", "initial velocity", default=None, unit="m/s"),
                },
            },
        ),
        "boundaries": Key(
            "variants",
            "walls made of boundary particles: tanks, solid boxes, and solids from meshes (type mesh, 3D: the "
            "lattice of the mesh's bounding box inside the closed surface, `layers` deep)",
            default=[],
            variants={
                "tank": {
                    **_BOUNDARY_COMMON,
                    "open_top": Key("bool", "leave out the wall above the fluid (against gravity)", default=False),
                },
                "box": dict(_BOUNDARY_COMMON),
                "mesh": {
                    **_MESH,
                    "layers": _BOUNDARY_COMMON["layers"],
                    "name": _BOUNDARY_COMMON["name"],
                    "motion": MOTION,
                },
            },
        ),
        "time": Key(
            "section",
            "simulated time",
            keys={
                "end": Key("float", "simulated time to reach", unit="s", low=0.0, low_open=True),
                "dt_min": Key(
                    "float",
                    "a time step below this stops the run as unstable",
                    default=1.0e-9,
                    unit="s",
                    low=0.0,
                    low_open=True,
                ),
            },
        ),
        "damping": Key(
            "blocks",
            "zones where the fluid's velocity is relaxed towards zero, as DualSPHysics' damping zones absorb waves "
            "at a flume's end: v <- v exp(-strength f dt), f rising linearly from 0 to 1 across the zone along "
            "axis, towards `towards`",
            default=[],
            keys={
                "min": Key("vector", "lower corner of the zone", unit="m"),
                "max": Key("vector", "upper corner of the zone", unit="m"),
                "axis": Key("choice", "direction of the ramp", choices=("x", "y", "z")),
                "towards": Key("choice", "where the damping is strongest", default="max", choices=("max", "min")),
                "strength": Key(
                    "float", "relaxation rate where f = 1", default=10.0, unit="1/s", low=0.0, low_open=True
                ),
            },
        ),
        "stop": Key(
            "section",
            "when a run stops early",
            default={},
            keys={
                "escaped_fraction": Key(
                    "float",
                    "fluid particles leaving the domain are removed (counted, last state kept in escaped.csv); "
                    "the run stops once more than this fraction of the fluid has left",
                    default=1.0e-3,
                    low=0.0,
                    high=1.0,
                ),
            },
        ),
        "probes": Key(
            "variants",
            "measurements written to probes.csv during the run (time in the first column)",
            default=[],
            variants={
                "front": {
                    "axis": Key(
                        "choice", "axis along which the largest fluid coordinate is taken", choices=("x", "y", "z")
                    ),
                    "name": Key("str", "column name (default: front_AXIS)", default=""),
                },
                "pressure": {
                    "point": Key(
                        "vector",
                        "where: pressure interpolated from fluid particles (Shepard); on the wall face "
                        "for a wall sensor",
                        unit="m",
                    ),
                    "normal": Key(
                        "vector",
                        "wall sensor: the wall's outward normal (into the fluid); the pressure is read h off the "
                        "wall and carried back to the face hydrostatically (zero: a point probe)",
                        default=None,
                    ),
                    "diameter": Key(
                        "float",
                        "wall sensor: diameter of its face, averaged over (0: a point)",
                        default=0.0,
                        unit="m",
                        low=0.0,
                    ),
                    "filter": Key(
                        "section",
                        "time filter of the written column (the raw value goes to NAME_raw)",
                        default=None,
                        keys={
                            "type": Key(
                                "choice",
                                "moving_average or lowpass (first order)",
                                choices=("moving_average", "lowpass"),
                            ),
                            "window": Key(
                                "float", "averaging window or time constant", unit="s", low=0.0, low_open=True
                            ),
                        },
                    ),
                    "name": Key("str", "column name (default: pressure_K)", default=""),
                },
                "height": {
                    "position": Key("vector", "where: the up coordinate is ignored", unit="m"),
                    "mode": Key(
                        "choice",
                        "column: the top of the water column standing on the floor; wetted: the floor plus the "
                        "length of the vertical line that is wet (what a wire gauge reads), splashes included",
                        choices=("column", "wetted"),
                        default="column",
                    ),
                    "name": Key("str", "column name (default: height_K)", default=""),
                },
                "force": {
                    "body": Key("str", "name of the boundary the fluid pushes on (boundaries[K].name)"),
                    "about": Key("vector", "point the moment is taken about", default=None, unit="m"),
                    "name": Key(
                        "str",
                        "column prefix (default: the body's name): NAME_Fx, NAME_Fy[, NAME_Fz] [N] and the moment "
                        "NAME_Mz (2D) or NAME_Mx, NAME_My, NAME_Mz (3D) [N m]; per metre of depth in 2D",
                        default="",
                    ),
                },
                "kinetic_energy": {"name": Key("str", "column name", default="")},
                "mass": {"name": Key("str", "column name", default="")},
                "max_velocity": {"name": Key("str", "column name", default="")},
            },
        ),
        "output": Key(
            "section",
            "what is written",
            default={},
            keys={
                "directory": Key("str", "output directory, relative to the scene file", default="out/{name}"),
                "fps": Key(
                    "float", "frames written per simulated second", default=50.0, unit="1/s", low=0.0, low_open=True
                ),
                "formats": Key("choices", "exporters to run", default=["vtk", "usd"], choices=EXPORTERS, min_items=0),
                "probe_fps": Key(
                    "float",
                    "probe samples per simulated second (auto: 10 per frame)",
                    default="auto",
                    unit="1/s",
                    low=0.0,
                    low_open=True,
                    auto=True,
                ),
            },
        ),
    },
)


def describe(key: Key = SCENE, path: str = "", indent: int = 0) -> list:
    """Lines of the scene reference (``python -m warp_sph --help-scene``)."""
    lines = []
    pad = "  " * indent
    items = list(key.keys.items())
    if key.kind == "variants":
        for tname, sub in key.variants.items():
            default = "  (the default: type may be left out)" if tname == key.default_variant else ""
            lines.append(f"{pad}- type: {tname}{default}")
            lines.extend(describe(Key("section", "", keys=sub), path, indent + 1))
        return lines
    for name, sub in items:
        bits = [sub.kind]
        if sub.unit:
            bits.append(f"[{sub.unit}]")
        if sub.choices:
            bits.append("one of " + ", ".join(str(c) for c in sub.choices))
        if sub.low is not None or sub.high is not None:
            lo = "" if sub.low is None else ("(" if sub.low_open else "[") + f"{sub.low:g}"
            hi = "" if sub.high is None else f"{sub.high:g}]"
            bits.append(f"range {lo or '(-inf'}, {hi or 'inf)'}")
        if sub.scheme:
            bits.append(f"{sub.scheme} only")
        if sub.default is REQUIRED:
            bits.append("required")
        elif sub.kind not in ("section", "blocks", "variants") and sub.default != "":
            bits.append(f"default {sub.default if sub.default is not None else 'zero vector'}")
        lines.append(f"{pad}{name}: {sub.doc}  ({'; '.join(bits)})")
        if sub.kind in ("section", "blocks", "variants"):
            lines.extend(describe(sub, f"{path}{name}.", indent + 1))
    return lines
