"""Geometry from meshes: sampling on the scene lattice against the box primitives, a sphere's volume, USD against
STL, and the refusal of bad meshes (one line naming the key path, exit 2, nothing written)."""

import math

import numpy as np
import pytest
import pyvista as pv

from tests.test_cli_api import _write
from tests.test_new_user import run_cli
from warp_sph.builder import build
from warp_sph.scene import SceneError, load_scene

DP = 0.02

BASE = {
    "dimensions": 3,
    "particle_spacing": DP,
    "domain": {"min": [0.0, 0.0, 0.0], "max": [1.0, 0.6, 0.6]},
    "gravity": [0.0, 0.0, -9.81],
    "fluid_blocks": [{"min": [0.0, 0.0, 0.0], "max": [0.2, 0.6, 0.3]}],
    "boundaries": [{"type": "tank", "min": [0.0, 0.0, 0.0], "max": [1.0, 0.6, 0.6]}],
    "time": {"end": 0.01},
    "output": {"formats": []},
}
# A box whose faces lie on the scene lattice's cell faces (multiples of dp from domain.min).
BOX = (0.5, 0.7, 0.2, 0.4, 0.0, 0.16)


def _scene(tmp_path, fluid=None, walls=None):
    data = dict(BASE)
    if fluid is not None:
        data["fluid_blocks"] = fluid
    if walls is not None:
        data["boundaries"] = BASE["boundaries"] + walls
    return load_scene(data, base_dir=tmp_path)


def _order(points):
    p = np.round(np.asarray(points, dtype=np.float64), 6)
    return np.lexsort(p.T[::-1])


def _sorted(points):
    return np.round(np.asarray(points, dtype=np.float64), 6)[_order(points)]


def _box_stl(tmp_path, bounds=BOX, name="box.stl"):
    pv.Box(bounds=bounds).triangulate().save(tmp_path / name)
    return name


def test_mesh_box_equals_box_primitive(tmp_path):
    """A box mesh on the lattice gives the same particles as the box primitive: as a solid wall (3 layers, the
    primitive's shell) and as a fluid block (the primitive's fill), exactly."""
    name = _box_stl(tmp_path)
    lo, hi = [BOX[0], BOX[2], BOX[4]], [BOX[1], BOX[3], BOX[5]]
    prim = build(_scene(tmp_path, walls=[{"type": "box", "min": lo, "max": hi, "layers": 3}]))
    mesh = build(_scene(tmp_path, walls=[{"type": "mesh", "file": name, "layers": 3}]))
    assert mesh.n_boundary == prim.n_boundary
    assert np.array_equal(_sorted(mesh.x[mesh.n_fluid :]), _sorted(prim.x[prim.n_fluid :]))
    fluid_prim = build(_scene(tmp_path, fluid=[{"min": lo, "max": hi}]))
    fluid_mesh = build(_scene(tmp_path, fluid=[{"type": "mesh", "file": name}]))
    assert fluid_mesh.n_fluid == fluid_prim.n_fluid == 10 * 10 * 8
    assert np.array_equal(_sorted(fluid_mesh.x[: fluid_mesh.n_fluid]), _sorted(fluid_prim.x[: fluid_prim.n_fluid]))
    # The same hydrostatic start, particle for particle.
    rho = [m.rho[: m.n_fluid][_order(m.x[: m.n_fluid])] for m in (fluid_mesh, fluid_prim)]
    assert np.allclose(rho[0], rho[1], rtol=0.0, atol=1e-3)


def test_spheric2_box_from_stl_runs_as_the_primitive():
    """The shipped dam_break_3d_mesh (SPHERIC Test 2's obstacle from scenes/meshes/spheric2_box.stl) builds the
    particles of dam_break_3d in the same order, to the STL's float32 round-off of the box's corners (6e-8 m
    measured; bound 1e-6 m = 2.5e-5 dp), and its gauges follow: over 20 steps each within 1e-4 relative
    (absolute where a gauge reads below 1, e.g. a dry height)."""
    from warp_sph.probes import Probes
    from warp_sph.references import scene_file
    from warp_sph.simulation import Simulation

    runs = []
    for name in ("dam_break_3d", "dam_break_3d_mesh"):
        sim = Simulation(load_scene(scene_file(name)), device="cpu")
        for _ in range(20):
            sim.step()
        runs.append((sim.model, Probes(sim).sample()))
    (a, pa), (b, pb) = runs
    assert a.n == b.n and np.abs(a.x - b.x).max() < 1e-6 and np.array_equal(a.rho, b.rho)
    pa, pb = np.nan_to_num(np.asarray(pa)), np.nan_to_num(np.asarray(pb))
    assert np.all(np.abs(pa - pb) <= 1e-4 * np.maximum(np.abs(pa), 1.0))


def test_sphere_fill_and_shell(tmp_path):
    """A sphere of radius R = 10 dp filled with fluid: every point of its lattice closer than R - dp to the centre
    is in (no holes), none farther than R + dp/2; the count matches 4/3 pi R^3 / dp^3 within 1.5 % (the
    lattice's surface error: measured +0.84 %). As a wall, 2 layers: the points within 2 dp of the surface,
    inside."""
    r0, c = 10 * DP, np.array([0.5, 0.3, 0.3])
    pv.Sphere(radius=r0, center=c.tolist(), theta_resolution=120, phi_resolution=120).save(tmp_path / "s.stl")
    m = build(_scene(tmp_path, fluid=[{"type": "mesh", "file": "s.stl"}], walls=[]))
    r = np.linalg.norm(m.x[: m.n_fluid] - c, axis=1)
    assert r.max() < r0 + 0.5 * DP
    volume = 4.0 / 3.0 * math.pi * r0**3 / DP**3
    print(f"sphere fill: {m.n_fluid} particles, {volume:.0f} expected ({m.n_fluid / volume - 1:+.2%})")
    assert abs(m.n_fluid / volume - 1.0) < 0.015
    # No holes: every point of the fill's own lattice deeper than dp inside the sphere is filled.
    planes = [np.unique(np.round(m.x[: m.n_fluid, a], 6)) for a in range(3)]
    lattice = np.stack(np.meshgrid(*planes, indexing="ij"), -1).reshape(-1, 3)
    deep = lattice[np.linalg.norm(lattice - c, axis=1) < r0 - DP]
    filled = {tuple(p) for p in np.round(m.x[: m.n_fluid], 6)}
    assert len(deep) > 3000 and all(tuple(p) in filled for p in np.round(deep, 6))
    w = build(_scene(tmp_path, walls=[{"type": "mesh", "file": "s.stl", "layers": 2}]))
    rb = np.linalg.norm(w.x[w.n_fluid :] - c, axis=1)
    near_sphere = rb < r0 + DP
    assert np.all(rb[near_sphere] < r0 + 0.01 * DP) and np.all(rb[near_sphere] > r0 - 2.0 * DP - 0.1 * DP)


def test_usd_mesh_equals_stl(tmp_path):
    """A UsdGeom.Mesh (quads, with a translate op on its prim) gives the particles of the same box as an STL."""
    from pxr import Gf, Usd, UsdGeom

    name = _box_stl(tmp_path)
    stage = Usd.Stage.CreateNew(str(tmp_path / "box.usda"))
    mesh = UsdGeom.Mesh.Define(stage, "/World/Box")
    x0, x1, y0, y1, z0, z1 = BOX
    shift = Gf.Vec3d(0.1, 0.0, 0.0)  # the prim's own transform, undone by the points
    corners = [(x, y, z) for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)]
    mesh.CreatePointsAttr([Gf.Vec3f(x - shift[0], y, z) for x, y, z in corners])
    faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    mesh.CreateFaceVertexCountsAttr([4] * 6)
    mesh.CreateFaceVertexIndicesAttr([i for f in faces for i in f])
    UsdGeom.Xformable(mesh).AddTranslateOp().Set(shift)
    stage.Save()
    a = build(_scene(tmp_path, fluid=[{"type": "mesh", "file": name}]))
    b = build(_scene(tmp_path, fluid=[{"type": "mesh", "file": "box.usda", "prim": "/World/Box"}]))
    assert np.array_equal(_sorted(a.x[: a.n_fluid]), _sorted(b.x[: b.n_fluid]))


def test_mesh_transform(tmp_path):
    """scale, then rotate (degrees about x, y, z), then translate: a box in mm, turned 90 degrees about z and
    moved, fills the same cells as the box given directly."""
    x0, x1, y0, y1, z0, z1 = BOX
    # In mm, centred, with x and y swapped: a 90 degree turn about z maps (x, y) to (-y, x).
    pv.Box(bounds=(-100.0, 100.0, -100.0, 100.0, 0.0, 160.0)).triangulate().save(tmp_path / "mm.stl")
    moved = {"type": "mesh", "file": "mm.stl", "scale": 0.001, "rotate": [0.0, 0.0, 90.0]}
    moved["translate"] = [0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0]
    a = build(_scene(tmp_path, fluid=[moved]))
    b = build(_scene(tmp_path, fluid=[{"min": [x0, y0, z0], "max": [x1, y1, z1]}]))
    assert np.array_equal(_sorted(a.x[: a.n_fluid]), _sorted(b.x[: b.n_fluid]))


def test_mesh_rotations_about_several_axes_apply_x_then_y_then_z(tmp_path):
    """rotate: [90, 90, 0] turns about x first, then about the fixed y axis (R = Ry Rx): the box
    [0, 0.1] x [0, 0.2] x [0, 0.3] goes by Rx to [0, 0.1] x [-0.3, 0] x [0, 0.2], then by Ry to
    [0, 0.2] x [-0.3, 0] x [-0.1, 0] (y first, then x, would give [0, 0.3] x [-0.2, 0] x [-0.1, 0]); with a third
    turn about z, [90, 90, 90], R = Rz Ry Rx maps it to [0, 0.3] x [0, 0.2] x [-0.1, 0]."""
    from types import SimpleNamespace

    from warp_sph import geometry

    pv.Box(bounds=(0.0, 0.1, 0.0, 0.2, 0.0, 0.3)).triangulate().save(tmp_path / "b.stl")
    for rotate, lo, hi in (
        ([90.0, 90.0, 0.0], [0.0, -0.3, -0.1], [0.2, 0.0, 0.0]),
        ([90.0, 90.0, 90.0], [0.0, 0.0, -0.1], [0.3, 0.2, 0.0]),
    ):
        section = SimpleNamespace(file="b.stl", prim="", scale=1.0, rotate=rotate, translate=[0.0, 0.0, 0.0])
        bounds = geometry.load(section, "fluid_blocks[0]", tmp_path, "scene").bounds
        np.testing.assert_allclose(bounds[0], lo, atol=1e-9)
        np.testing.assert_allclose(bounds[1], hi, atol=1e-9)


def _open_box(tmp_path):
    box = pv.Box(bounds=BOX).triangulate()
    box.remove_cells([0, 1], inplace=True)  # one face (two triangles) off: 4 open edges
    box.save(tmp_path / "open.stl")
    return "open.stl"


BAD = [
    (
        lambda p: [{"type": "mesh", "file": _box_stl(p, bounds=(0.0, 300.0, 0.0, 300.0, 0.0, 160.0), name="mm.stl")}],
        "fluid",
        "fluid_blocks[0].scale",
        "in millimetres (scale: 0.001)",
    ),
    (lambda p: [{"type": "mesh", "file": "missing.stl"}], "fluid", "fluid_blocks[0].file", "no such file"),
    (
        lambda p: (p / "junk.stl").write_text("not a mesh") and [{"type": "mesh", "file": "junk.stl"}],
        "walls",
        "boundaries[1].file",
        "cannot be read as a mesh",
    ),
    (lambda p: [{"type": "mesh", "file": _open_box(p)}], "fluid", "fluid_blocks[0].file", "not closed (4 open edges)"),
    (
        lambda p: [{"type": "mesh", "file": _box_stl(p), "translate": [5.0, 0.0, 0.0]}],
        "walls",
        "boundaries[1]",
        "lies wholly outside the domain",
    ),
    (
        lambda p: [{"type": "mesh", "file": _box_stl(p), "scale": 0.01}],
        "fluid",
        "fluid_blocks[0]",
        "yields no fluid particles at particle_spacing 0.02 m",
    ),
    (lambda p: [{"type": "mesh", "file": _box_stl(p), "scale": 0.0}], "fluid", "fluid_blocks[0].scale", "must be > 0"),
    (
        lambda p: [{"type": "mesh", "file": (p / _box_stl(p)).rename(p / "b.txt").name}],
        "walls",
        "boundaries[1].file",
        "unknown mesh format '.txt'",
    ),
    (
        lambda p: (
            [{"type": "mesh", "file": "b.usda", "prim": "/Nope"}] if (p / "b.usda").write_text("#usda 1.0\n") else None
        ),
        "fluid",
        "fluid_blocks[0].prim",
        "is not a UsdGeom.Mesh",
    ),
]


@pytest.mark.parametrize("make,where,key_path,words", BAD, ids=[b[3] for b in BAD])
def test_bad_mesh_is_refused(tmp_path, make, where, key_path, words):
    """Each bad mesh: a SceneError naming the key path and the problem, before any particle is built."""
    items = make(tmp_path)
    with pytest.raises(SceneError) as err:
        scene = _scene(tmp_path, **({"fluid": items} if where == "fluid" else {"walls": items}))
        build(scene)
    assert f"{key_path}: " in str(err.value) and words in str(err.value), str(err.value)


def test_bad_mesh_through_the_command_line(tmp_path):
    """As a user runs it: exit 2, one line naming the file, the key path and the open edges; nothing written."""
    data = dict(BASE, fluid_blocks=[{"type": "mesh", "file": _open_box(tmp_path)}])
    scene = _write(tmp_path, data)
    r = run_cli(scene, "--device", "cpu", timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert f"{scene}: fluid_blocks[0].file: " in r.stderr and "4 open edges" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def test_mesh_in_2d_is_refused(tmp_path):
    data = {
        "dimensions": 2,
        "particle_spacing": DP,
        "domain": {"min": [0.0, 0.0], "max": [1.0, 1.0]},
        "fluid_blocks": [{"type": "mesh", "file": "box.stl"}],
        "time": {"end": 0.1},
    }
    with pytest.raises(SceneError, match=r"fluid_blocks\[0\].type: mesh needs dimensions: 3"):
        load_scene(data, base_dir=tmp_path)


@pytest.mark.slow
def test_spheric2_gauges_from_stl_box_match_the_primitive():
    """The mesh obstacle's check at a coarse spacing (dp = 0.04 m): dam_break_3d with its obstacle from the STL
    gives the gauges of the box primitive through the impact on the box (to t = 0.6 s): each gauge's RMS
    difference within 1 % of the primitive's peak (measured over 0.8 s: heights identical, P1 0.19 %,
    P3 0.09 %; the STL's float32 corners are the only difference)."""
    from warp_sph.probes import Probes
    from warp_sph.references import scene_file
    from warp_sph.simulation import Simulation

    series = []
    for name in ("dam_break_3d", "dam_break_3d_mesh"):
        sim = Simulation(load_scene(scene_file(name)), device="cpu")
        probes = Probes(sim)
        rows = []
        sim.run(end_time=0.6, fps=20.0, on_sample=lambda s, p=probes, r=rows: r.append(p.sample()), sample_fps=200.0)
        series.append((probes.names, np.nan_to_num(np.array(rows))))
    (names, a), (_, b) = series
    for k, gauge in enumerate(names):
        peak = np.abs(a[:, k]).max()
        rms = np.sqrt(np.mean((a[:, k] - b[:, k]) ** 2))
        print(f"{gauge}: peak {peak:.4g}, rms difference {rms / max(peak, 1e-12):.3%}")
        assert rms <= 0.01 * peak
