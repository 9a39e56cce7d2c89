"""Exporters: what the VTK and USD files hold, read back with pyvista and pxr, equals what was written."""

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from warp_sph.io.output import OutputWriter
from warp_sph.scene import load_scene
from warp_sph.simulation import Simulation


def tiny_scene(tmp_path, dims=2, end=0.02):
    v = [0.0] * dims
    lo = [0.0] * dims
    return load_scene(
        {
            "name": "tiny",
            "dimensions": dims,
            "particle_spacing": 0.01,
            "domain": {"min": lo, "max": [0.2] * dims},
            "gravity": v[:-1] + [-9.81],
            "fluid_blocks": [{"min": lo, "max": [0.05] * (dims - 1) + [0.1]}],
            "boundaries": [{"type": "tank", "min": lo, "max": [0.2] * (dims - 1) + [0.15], "open_top": True}],
            "time": {"end": end},
            "output": {"fps": 100, "directory": str(tmp_path / "out")},
        },
        base_dir=tmp_path,
    )


def usd_check(path):
    """Errors usdchecker would report for the stage at ``path``."""
    from pxr import Usd, UsdUtils

    try:
        from pxr import UsdValidation
    except ImportError:
        checker = UsdUtils.ComplianceChecker()
        checker.CheckCompliance(str(path))
        return list(checker.GetErrors()) + list(checker.GetFailedChecks())
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(path)))
    return [e.GetMessage() for e in errors]


@pytest.mark.parametrize("dims", [2, 3])
def test_vtk_and_usd_read_back(tmp_path, dims):
    pv = pytest.importorskip("pyvista")
    from pxr import Usd, UsdGeom

    scene = tiny_scene(tmp_path, dims)
    sim = Simulation(scene, device="cpu")
    out = tmp_path / "out"
    writer = OutputWriter(out, ["vtk", "usd"], sim.run_info())
    written = {}

    def on_frame(s, k):
        writer.write_frame(s.time, s.fluid())
        written[k] = (s.time, s.fluid())

    sim.run(on_frame=on_frame)
    writer.close(sim.summary())
    assert sorted(written) == [0, 1, 2]

    # .pvd: one DataSet per frame with the simulated time.
    root = ET.parse(out / "tiny.pvd").getroot()
    sets = root.findall("./Collection/DataSet")
    assert [float(d.get("timestep")) for d in sets] == pytest.approx([written[k][0] for k in range(3)])
    for k, ds in enumerate(sets):
        mesh = pv.read(out / ds.get("file"))
        f = written[k][1]
        n = len(f["position"])
        assert mesh.n_points == n and mesh.n_cells == n
        np.testing.assert_array_equal(mesh.points[:, :dims], f["position"])
        if dims == 2:
            assert np.all(mesh.points[:, 2] == 0) and np.all(mesh["velocity"][:, 2] == 0)
        np.testing.assert_array_equal(mesh["velocity"][:, :dims], f["velocity"])
        np.testing.assert_array_equal(mesh["density"], f["density"])
        np.testing.assert_array_equal(mesh["pressure"], f["pressure"])
    b = pv.read(out / "tiny_boundary.vtp")
    np.testing.assert_array_equal(b.points[:, :dims], sim.boundary()["position"])

    stage = Usd.Stage.Open(str(out / "tiny.usda"))
    assert stage.GetTimeCodesPerSecond() == 100.0
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert UsdGeom.GetStageUpAxis(stage) == (UsdGeom.Tokens.y if dims == 2 else UsdGeom.Tokens.z)
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, 2.0)
    pts = UsdGeom.Points(stage.GetPrimAtPath("/World/Fluid"))
    pv_api = UsdGeom.PrimvarsAPI(pts)
    for k in range(3):
        f = written[k][1]
        got = np.array(pts.GetPointsAttr().Get(k))
        np.testing.assert_array_equal(got[:, :dims], f["position"])
        np.testing.assert_array_equal(np.array(pts.GetVelocitiesAttr().Get(k))[:, :dims], f["velocity"])
        np.testing.assert_array_equal(np.array(pv_api.GetPrimvar("density").Get(k)), f["density"])
        np.testing.assert_array_equal(np.array(pv_api.GetPrimvar("pressure").Get(k)), f["pressure"])
    bnd = UsdGeom.Points(stage.GetPrimAtPath("/World/Boundary"))
    assert len(bnd.GetPointsAttr().Get()) == sim.n_boundary
    assert np.all(np.array(pts.GetWidthsAttr().Get(1)) == np.float32(sim.model.dp))
    colors = np.array(pv_api.GetPrimvar("displayColor").Get(2))
    assert colors.shape == (len(written[2][1]["position"]), 3) and np.all((colors >= 0) & (colors <= 1))

    # usdchecker's rules pass: usd-core >= 25 runs them as the UsdValidation validators, older releases
    # as UsdUtils.ComplianceChecker.
    assert usd_check(out / "tiny.usda") == []

    info = json.loads((out / "run.json").read_text())
    assert info["particles_fluid"] == sim.n_fluid and info["particles_boundary"] == sim.n_boundary
    assert info["steps"] == sim.steps and info["simulated_time"] == pytest.approx(0.02)
    assert info["device"] == "cpu" and info["frames"] == 3 and info["wall_time_s"] > 0
