"""Loading and validating scenes: strict keys, typed values, ranges and geometry, before any work starts.

A scene is a YAML file (or a dict) described key by key in :mod:`warp_sph.schema`. Every problem is
reported as a :class:`SceneError` whose message names the file, the key path and the bad value, e.g.
``dam.yaml: material.viscosty: unknown key (did you mean 'viscosity'?)``.
"""

import difflib
import math
import pathlib
from types import SimpleNamespace

import numpy as np
import yaml

from warp_sph.errors import SceneError
from warp_sph.schema import REQUIRED, SCENE, Key
from warp_sph.smoothing import KERNELS


class Section(SimpleNamespace):
    """A validated block of a scene; keys are attributes."""

    def to_dict(self) -> dict:
        def plain(v):
            if isinstance(v, Section):
                return v.to_dict()
            if isinstance(v, list):
                return [plain(x) for x in v]
            return v

        return {k: plain(v) for k, v in vars(self).items()}


class Scene(Section):
    """A validated scene. ``base_dir`` is where relative paths are resolved; ``source`` names the file."""

    def to_dict(self) -> dict:
        """The scene as plain data that loads back to the same scene: every key, defaults filled in, except the
        ``solver`` keys of other schemes than the scene's (which it does not read and may not give)."""
        out = super().to_dict()
        keys = SCENE.keys["solver"].keys
        scheme = out["solver"]["scheme"]
        out["solver"] = {k: v for k, v in out["solver"].items() if keys[k].scheme in ("", scheme)}
        return out


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice in one mapping (PyYAML keeps the last one silently)."""


def _construct_mapping(loader, node, deep=False):
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            mark = key_node.start_mark
            raise yaml.constructor.ConstructorError(
                None, None, f"key '{key}' appears twice (line {mark.line + 1}, column {mark.column + 1})", mark
            )
        seen[key] = True
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def load_scene(source, base_dir=None) -> Scene:
    """Reads and validates a scene.

    Args:
        source: Path of a YAML file, or a dict with the same structure.
        base_dir: Directory for relative paths when ``source`` is a dict (default: current directory).

    Returns:
        The validated scene with every default filled in.

    Raises:
        SceneError: On any problem with the file or its content.
    """
    if isinstance(source, dict):
        return validate(source, base_dir=pathlib.Path(base_dir or ".").resolve(), source="scene")
    path = pathlib.Path(source)
    name = str(source)
    if not path.exists():
        raise SceneError("", "no such file", name)
    if path.is_dir():
        raise SceneError("", "is a directory, not a scene file", name)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise SceneError("", f"cannot be read ({err})", name) from None
    try:
        data = yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(err, "problem", None) or str(err)
        raise SceneError("", f"YAML syntax error at {where}{problem}", name) from None
    if data is None:
        raise SceneError("", "the scene is empty", name)
    if not isinstance(data, dict):
        raise SceneError("", f"a scene must be a mapping of keys, got {type(data).__name__}", name)
    return validate(data, base_dir=path.resolve().parent, source=name)


def validate(data: dict, base_dir: pathlib.Path, source: str = "scene") -> Scene:
    """Validates a scene dict (see :func:`load_scene`)."""
    if not data:
        raise SceneError("", "the scene is empty", source)
    dims = data.get("dimensions")
    if dims not in (2, 3):
        raise SceneError("dimensions", f"must be 2 or 3, got {dims!r}", source)
    checker = _Checker(dims, source)
    values = checker.section(SCENE, data, "")
    scene = Scene(**vars(values))
    _check_scheme_keys(data.get("solver"), scene.solver.scheme, source)
    scene.base_dir = base_dir
    scene.source = source
    _check_geometry(scene, source)
    return scene


def _check_scheme_keys(raw, scheme: str, source: str):
    """Refuses a ``solver`` key given to a scene whose scheme does not read it (e.g. sound_speed for dfsph)."""
    if not isinstance(raw, dict):
        return
    keys = SCENE.keys["solver"].keys
    for name in raw:
        owner = keys[name].scheme
        if owner and owner != scheme:
            others = [k for k, key in keys.items() if key.scheme == scheme]
            hint = f"; {scheme} reads {', '.join(others)}" if others else ""
            raise SceneError(
                f"solver.{name}",
                f"applies to solver.scheme {owner} only, and this scene's scheme is {scheme}{hint}",
                source,
            )


class _Checker:
    def __init__(self, dims: int, source: str):
        self.dims = dims
        self.source = source

    def fail(self, path, problem):
        raise SceneError(path, problem, self.source)

    def section(self, key: Key, data, path: str) -> Section:
        if not isinstance(data, dict):
            self.fail(path.rstrip("."), f"must be a mapping of keys, got {data!r}")
        for name in data:
            if name not in key.keys:
                near = difflib.get_close_matches(str(name), list(key.keys), n=1, cutoff=0.6)
                hint = f" (did you mean '{near[0]}'?)" if near else f" (valid keys: {', '.join(key.keys)})"
                self.fail(f"{path}{name}", f"unknown key{hint}")
        out = {}
        for name, sub in key.keys.items():
            out[name] = self.value(sub, data.get(name, REQUIRED), f"{path}{name}")
        return Section(**out)

    def value(self, key: Key, raw, path: str):
        if raw is REQUIRED or raw is None and key.default is not None:
            if key.default is REQUIRED:
                self.fail(path, "missing required key")
            raw = key.default
            if raw is None and key.kind == "section":
                return None  # an optional block left out
            if key.kind in ("section", "blocks", "variants", "choices", "vector"):
                return self.value(key, raw, path)
            return raw
        kind = key.kind
        if key.auto and raw == "auto":
            return "auto"
        if kind == "section":
            if raw is None and key.default is None:
                return None
            return self.section(key, raw, path + ".")
        if kind in ("blocks", "variants"):
            if not isinstance(raw, list):
                self.fail(path, f"must be a list, got {raw!r}")
            if len(raw) < key.min_items:
                self.fail(path, f"needs at least {key.min_items} item(s), got {len(raw)}")
            items = []
            for i, item in enumerate(raw):
                ipath = f"{path}[{i}]"
                if kind == "blocks":
                    items.append(self.section(key, item, ipath + "."))
                    continue
                if not isinstance(item, dict):
                    self.fail(ipath, f"must be a mapping of keys, got {item!r}")
                tname = item.get("type", key.default_variant or None)
                if tname not in key.variants:
                    self.fail(f"{ipath}.type", f"must be one of {', '.join(key.variants)}, got {tname!r}")
                rest = {k: v for k, v in item.items() if k != "type"}
                sec = self.section(Key("section", "", keys=key.variants[tname]), rest, ipath + ".")
                sec.type = tname
                items.append(sec)
            return items
        if kind == "vector":
            if raw is None:
                return [0.0] * self.dims
            if not isinstance(raw, list | tuple) or not all(_is_number(c) for c in raw):
                self.fail(path, f"must be a list of {self.dims} numbers, got {raw!r}")
            if len(raw) != self.dims:
                self.fail(path, f"must have {self.dims} components (dimensions: {self.dims}), got {len(raw)}: {raw!r}")
            if not all(math.isfinite(c) for c in raw):
                self.fail(path, f"must be finite, got {raw!r}")
            return [float(c) for c in raw]
        if kind == "choice":
            if raw not in key.choices:
                self.fail(path, f"must be one of {', '.join(str(c) for c in key.choices)}, got {raw!r}")
            return raw
        if kind == "choices":
            if isinstance(raw, str):
                raw = [raw]
            if not isinstance(raw, list):
                self.fail(path, f"must be a list of {', '.join(key.choices)}, got {raw!r}")
            for item in raw:
                if item not in key.choices:
                    self.fail(path, f"unknown name {item!r} (valid: {', '.join(key.choices)})")
            return list(dict.fromkeys(raw))
        if kind == "bool":
            if not isinstance(raw, bool):
                self.fail(path, f"must be true or false, got {raw!r}")
            return raw
        if kind == "str":
            if not isinstance(raw, str):
                self.fail(path, f"must be a string, got {raw!r}")
            return raw
        # float or int
        if kind == "int":
            if isinstance(raw, bool) or not isinstance(raw, int):
                extra = " or auto" if key.auto else ""
                self.fail(path, f"must be a whole number{extra}, got {raw!r}")
        elif not _is_number(raw):
            extra = " or auto" if key.auto else ""
            self.fail(path, f"must be a number{extra}, got {raw!r}")
        if not math.isfinite(raw):
            self.fail(path, f"must be finite, got {raw!r}")
        unit = f" {key.unit}" if key.unit else ""
        if key.low is not None and (raw < key.low or (key.low_open and raw == key.low)):
            op = ">" if key.low_open else ">="
            self.fail(path, f"must be {op} {key.low:g}{unit}, got {raw!r}")
        if key.high is not None and raw > key.high:
            self.fail(path, f"must be <= {key.high:g}{unit}, got {raw!r}")
        return float(raw) if kind == "float" else int(raw)


def _is_number(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def body_names(scene: Scene) -> list:
    """Every boundary's name: its ``name``, or boundary_K (K its index)."""
    return [b.name or f"boundary_{i}" for i, b in enumerate(scene.boundaries)]


# A placed mesh this many times larger than the domain is taken for one in other units (mm, cm).
MESH_UNITS_RATIO = 20.0


def _check_mesh(scene: Scene, sec, path: str, fill: bool):
    """A mesh boundary or fluid block: 3D, readable, not wholly outside the domain, closed if it is filled."""
    from warp_sph import geometry

    if scene.dimensions != 3:
        raise SceneError(f"{path}.type", "mesh needs dimensions: 3 (meshes are surfaces in 3D)", scene.source)
    mesh = geometry.load(sec, path, scene.base_dir, scene.source)
    lo, hi = mesh.bounds
    extent = hi - lo
    if not np.all(np.isfinite(mesh.points)) or np.count_nonzero(extent > 0.0) < (3 if fill else 2):
        raise SceneError(
            path,
            f"the placed mesh is degenerate: extent {np.round(extent, 9).tolist()} m (check scale and rotate)",
            scene.source,
        )
    dmin, dmax = np.array(scene.domain.min), np.array(scene.domain.max)
    ratio = float(np.max(extent)) / float(np.max(dmax - dmin))
    if ratio > MESH_UNITS_RATIO:
        # A mesh drawn in mm or cm placed in a domain in metres: say so, rather than let the particle count
        # refuse it with advice about particle_spacing.
        guess = "millimetres (scale: 0.001)" if ratio > 200.0 else "centimetres (scale: 0.01)"
        raise SceneError(
            f"{path}.scale",
            f"{mesh.label} is {np.round(extent, 6).tolist()} m across, {ratio:.0f}x the domain's largest side: is "
            f"the file in {guess}? (scale is {sec.scale!r})",
            scene.source,
        )
    if np.any(hi < dmin) or np.any(lo > dmax):
        raise SceneError(
            path,
            f"{mesh.label} lies wholly outside the domain {scene.domain.min}..{scene.domain.max}: its bounds are "
            f"{np.round(lo, 6).tolist()}..{np.round(hi, 6).tolist()} (check scale, rotate, translate and the "
            "file's units)",
            scene.source,
        )
    if fill:
        open_edges = mesh.open_edges()
        if open_edges:
            raise SceneError(
                f"{path}.file",
                f"{mesh.label} is not closed ({open_edges} open edges): a mesh filled with fluid must be watertight",
                scene.source,
            )


def _check_geometry(scene: Scene, source: str):
    """Cross-key checks: boxes ordered, blocks inside the domain, no fluid inside a solid, sane h."""

    def fail(path, problem):
        raise SceneError(path, problem, source)

    dp = scene.particle_spacing
    d = scene.dimensions

    def ordered(lo, hi, path):
        for a in range(d):
            if not lo[a] < hi[a]:
                fail(f"{path}.max", f"must be greater than {path}.min in every component, got min {lo} max {hi}")

    ordered(scene.domain.min, scene.domain.max, "domain")
    for axis in scene.periodic:
        if "xyz".index(axis) >= d:
            fail("periodic", f"axis {axis!r} does not exist in {d}D (valid: {', '.join('xyz'[:d])})")
    boxes = []
    for i, b in enumerate(scene.boundaries):
        if b.type == "mesh":
            _check_mesh(scene, b, f"boundaries[{i}]", fill=False)
            continue
        ordered(b.min, b.max, f"boundaries[{i}]")
        if b.type == "tank" and scene.periodic:
            fail(f"boundaries[{i}].type", "a tank closes every axis; with periodic axes make the walls from boxes")
        if b.type == "box":
            boxes.append((i, b))
    eps = 1e-9 * dp
    for i, blk in enumerate(scene.fluid_blocks):
        path = f"fluid_blocks[{i}]"
        if blk.type == "mesh":
            _check_mesh(scene, blk, path, fill=True)
            continue
        ordered(blk.min, blk.max, path)
        for a in range(d):
            if blk.max[a] - blk.min[a] < dp * (1 - 1e-9):
                fail(
                    path, f"is smaller than one particle spacing ({dp:g} m) along axis {a}: min {blk.min} max {blk.max}"
                )
            if blk.min[a] < scene.domain.min[a] - eps or blk.max[a] > scene.domain.max[a] + eps:
                fail(
                    path, f"lies outside the domain {scene.domain.min}..{scene.domain.max}: min {blk.min} max {blk.max}"
                )
        for j, box in boxes:
            if all(blk.min[a] < box.max[a] - eps and box.min[a] < blk.max[a] - eps for a in range(d)):
                fail(path, f"overlaps the solid box boundaries[{j}] (min {box.min} max {box.max})")
        for j in range(i):
            other = scene.fluid_blocks[j]
            if other.type == "mesh":
                continue
            if all(blk.min[a] < other.max[a] - eps and other.min[a] < blk.max[a] - eps for a in range(d)):
                fail(path, f"overlaps fluid_blocks[{j}]")
    s = scene.solver
    info = KERNELS[s.kernel]
    ratio = info.default_ratio if s.smoothing_ratio == "auto" else s.smoothing_ratio
    support = info.support * ratio
    if not 1.5 <= support <= 8.0:
        fail(
            "solver.smoothing_ratio",
            f"gives a support radius of {support:g} dp for {s.kernel} (support {info.support:g} h); "
            f"it must lie in [1.5, 8] dp, got {s.smoothing_ratio!r}",
        )
    if s.scheme == "wcsph" and s.sound_speed == "auto" and s.expected_max_speed == "auto":
        g = math.sqrt(sum(c * c for c in scene.gravity))
        vmax = max(math.sqrt(sum(c * c for c in b.velocity)) for b in scene.fluid_blocks)
        if g == 0.0 and vmax == 0.0:
            fail(
                "solver.sound_speed",
                "auto needs gravity, an initial velocity or solver.expected_max_speed to scale from; "
                "give a number [m/s]",
            )
    for i, z in enumerate(scene.damping):
        ordered(z.min, z.max, f"damping[{i}]")
        if "xyz".index(z.axis) >= d:
            fail(f"damping[{i}].axis", f"axis {z.axis!r} does not exist in {d}D")
    from warp_sph import motion

    motion.check(scene)
    names = body_names(scene)
    for i in range(len(names)):
        if names[i] in names[:i]:
            fail(f"boundaries[{i}].name", f"{names[i]!r} is already the name of boundaries[{names.index(names[i])}]")
    for k, p in enumerate(scene.probes):
        if p.type == "force" and p.body not in names:
            fail(f"probes[{k}].body", f"no boundary is named {p.body!r} (boundaries: {', '.join(names) or 'none'})")
    if scene.name == "":
        scene.name = pathlib.Path(source).stem if source != "scene" else "scene"
