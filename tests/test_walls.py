"""Walls: mDBC's ghost nodes and their interpolation, and no wall model lets fluid through.

mDBC (English et al. 2022) gives each wall particle b a ghost node x_g = x_b + g_b mirrored through the wall's
face (``warp_sph.walls``); its density is the first-order corrected interpolation of the fluid's at x_g,
extrapolated back to x_b (``kernels.corrections.MDBC``). The interpolation is checked against the same
equations in float64 NumPy, and on a linear density field, which it must reproduce exactly.
"""

import math

import numpy as np
import pytest

from warp_sph import walls
from warp_sph.scene import load_scene
from warp_sph.simulation import Simulation

RHO0 = 1000.0
G = 9.81

# A 2D tank with a box on its floor, the fluid around the box (split in three blocks), at dp = 0.01 m.
POOL = {
    "name": "pool",
    "dimensions": 2,
    "particle_spacing": 0.01,
    "domain": {"min": [0.0, 0.0], "max": [0.2, 0.2]},
    "gravity": [0.0, -G],
    "material": {"density": RHO0, "viscosity": 1.0e-6},
    "solver": {"kernel": "wendland_c2", "smoothing_ratio": 1.3, "sound_speed": 20.0, "boundary_model": "mdbc"},
    "fluid_blocks": [
        {"min": [0.0, 0.0], "max": [0.08, 0.12]},
        {"min": [0.12, 0.0], "max": [0.2, 0.12]},
        {"min": [0.08, 0.04], "max": [0.12, 0.12]},
    ],
    "boundaries": [
        {"type": "tank", "min": [0.0, 0.0], "max": [0.2, 0.2], "open_top": True},
        {"type": "box", "min": [0.08, 0.0], "max": [0.12, 0.04], "name": "step"},
    ],
    "time": {"end": 0.01},
}


def _wendland_c2(r, h, dim):
    """W and dW/dr of Wendland C2 (support 2h): W = alpha_d / h^d (1 - q/2)^4 (2q + 1), alpha_2 = 7/(4 pi),
    alpha_3 = 21/(16 pi)."""
    alpha = (7.0 / (4.0 * math.pi) if dim == 2 else 21.0 / (16.0 * math.pi)) / h**dim
    q = r / h
    s = np.clip(1.0 - 0.5 * q, 0.0, None)
    return alpha * s**4 * (2.0 * q + 1.0), alpha / h * (-5.0 * q * s**3)


def _mdbc_reference(x, rho, sim):
    """Each wall particle's mDBC density (before the rho0 floor) and |det A|, float64: the corrected system at its
    ghost node over all fluid particles, rho_b = rho_g - g_b . grad rho_g (``kernels.corrections.MDBC``)."""
    m = sim.model
    d, n_f = m.dimensions, m.n_fluid
    h = 0.5 * m.support
    xf, vol = x[:n_f, :d], m.mass / rho[:n_f]
    out, dets = np.zeros(m.n_boundary), np.zeros(m.n_boundary)
    for b in range(m.n_boundary):
        g = m.ghost[b, :d].astype(np.float64)
        rij = x[n_f + b, :d] + g - xf  # x_g - x_j
        r = np.linalg.norm(rij, axis=1)
        w, dw = _wendland_c2(r, h, d)
        grad = rij * (dw / np.where(r > 0.0, r, 1.0))[:, None]
        rows = np.concatenate([w[:, None], grad], axis=1)  # W, grad W
        cols = np.concatenate([np.ones((len(r), 1)), -rij], axis=1)  # 1, x_j - x_g
        a = np.einsum("j,jr,jc->rc", vol, rows, cols)
        rhs = m.mass * rows.sum(axis=0)
        dets[b] = abs(np.linalg.det(a))
        if dets[b] >= 1.0e-3:
            s = np.linalg.solve(a, rhs)
            out[b] = s[0] - g @ s[1:]
        else:
            out[b] = rhs[0] / a[0, 0] if a[0, 0] > 0.0 else RHO0
    return out, dets


def _device_wall_density(sim):
    """The MDBC pass's wall densities of the current state, by boundary index."""
    s = sim.scheme
    s.sort(sim.state)
    s.complete(s.sorted.rec)
    ids = s.sorted.ids.numpy()
    rho = np.abs(s.sorted.rec.x_rho.numpy()[:, 3])
    out = np.zeros(sim.model.n_boundary)
    wall = ids >= sim.model.n_fluid
    out[ids[wall] - sim.model.n_fluid] = rho[wall]
    return out


def test_mdbc_interpolation_equals_brute_force_and_reproduces_a_linear_field(device, tmp_path):
    """On a jittered fluid (0.2 dp) carrying the linear density rho = rho0 (1.01 + 0.2 (x + 0.05) + 0.2 (0.25 - y)) [x,
    y in m] (at least 1.01 rho0 at every wall particle, so the rho0 floor never acts): every wall particle's density
    equals the float64 evaluation of the same system (on the uploaded fp32 inputs) within 2.5e-6 rho0 (fp32 sums and
    4 x 4 inverse: measured 1.1e-6, 10 float32 steps), and where the ghost node's system is regular, the linear
    field's value at the wall particle itself within 2.5e-6 rho0 (the first-order correction reproduces a linear
    field whatever the particles' arrangement; measured 1.2e-6). 156 of the 214 wall particles (all but those above
    the water) are checked this way."""
    sim = Simulation(load_scene(POOL, base_dir=tmp_path), device=device)
    m = sim.model
    rng = np.random.default_rng(5)
    x = m.x.astype(np.float64).copy()
    x[: m.n_fluid, :2] += rng.uniform(-0.2, 0.2, (m.n_fluid, 2)) * m.dp

    def linear(p):
        return RHO0 * (1.01 + 0.2 * (p[:, 0] + 0.05) + 0.2 * (0.25 - p[:, 1]))

    rho = m.rho.astype(np.float64).copy()
    rho[: m.n_fluid] = linear(x[: m.n_fluid])
    sim.state.upload(x, np.zeros_like(x), rho)
    x, rho = x.astype(np.float32).astype(np.float64), rho.astype(np.float32).astype(np.float64)  # as uploaded
    ref, dets = _mdbc_reference(x, rho, sim)
    got = _device_wall_density(sim)
    regular = dets >= 1.0e-3
    brute = np.abs(got - np.maximum(ref, RHO0)).max() / RHO0
    err = np.abs(got - linear(x[m.n_fluid :]))[regular] / RHO0
    print(f"{regular.sum()} of {m.n_boundary} regular; brute force {brute:.2e}, linear field {err.max():.2e}")
    assert brute < 2.5e-6
    assert regular.sum() > 0.4 * m.n_boundary and err.max() < 2.5e-6


# A closed 3D tank 0.1 m wide with a box on its floor and a box in the water, dp = 5 mm (each box 4 particles a side).
BOXES = {
    "name": "boxes",
    "dimensions": 3,
    "particle_spacing": 0.005,
    "domain": {"min": [0.0, 0.0, 0.0], "max": [0.1, 0.1, 0.1]},
    "gravity": [0.0, 0.0, -G],
    "solver": {"boundary_model": "mdbc"},
    "fluid_blocks": [{"min": [0.0, 0.0, 0.08], "max": [0.1, 0.1, 0.1]}],
    "boundaries": [
        {"type": "tank", "min": [0.0, 0.0, 0.0], "max": [0.1, 0.1, 0.1], "open_top": False},
        {"type": "box", "min": [0.02, 0.02, 0.0], "max": [0.04, 0.04, 0.02], "name": "floor_box"},
        {"type": "box", "min": [0.06, 0.06, 0.04], "max": [0.08, 0.08, 0.06], "name": "free_box"},
    ],
    "time": {"end": 0.01},
}


def _ghosts(data, tmp_path):
    """The built model and, per boundary name, its particles' positions and ghost offsets (float64)."""
    from warp_sph.builder import build

    m = build(load_scene(data, base_dir=tmp_path))
    out = {}
    for name, (first, end) in m.bodies.items():
        out[name] = (m.x[first:end].astype(np.float64), m.ghost[first - m.n_fluid : end - m.n_fluid].astype(np.float64))
    return m, out


def test_ghost_nodes_of_a_tank_and_boxes_mirror_through_faces_edges_and_corners(tmp_path):
    """The ghost node x_g = x_b + g_b is x_b mirrored through the nearest point x_s of the face the fluid sees
    (g_b = 2 (x_s - x_b)): for a tank, x_s is the nearest point of its inside box, so face particles mirror along
    one axis, edge particles along two and corner particles along three; a free box's corner particle mirrors
    through its corner, a face particle through its face; a box on the floor never mirrors into the floor."""
    m, g = _ghosts(BOXES, tmp_path)
    dp = m.dp
    x, off = g["boundary_0"]
    lo, hi = np.zeros(3), np.full(3, 0.1)
    mid = x + 0.5 * off  # the mirror point: on the tank's inside face, the nearest point of the inside box
    assert np.all(mid >= lo - 1e-6) and np.all(mid <= hi + 1e-6)
    assert np.allclose(np.linalg.norm(0.5 * off, axis=1), np.linalg.norm(x - np.clip(x, lo, hi), axis=1), atol=1e-6)
    axes = np.count_nonzero(np.abs(off) > 1e-6, axis=1)
    outside = np.count_nonzero((x < lo) | (x > hi), axis=1)
    assert np.array_equal(axes, outside) and set(axes) == {1, 2, 3}  # faces, edges and corners all present

    x, off = g["free_box"]
    b_lo, b_hi = np.array([0.06, 0.06, 0.04]), np.array([0.08, 0.08, 0.06])
    corner = np.argmin(np.linalg.norm(x - b_lo, axis=1))  # the particle dp/2 in from the box's lower corner
    assert np.allclose(off[corner], -dp, atol=1e-6)  # through the corner: (-dp, -dp, -dp)
    face = np.argmin(np.linalg.norm(x - (b_lo + np.array([0.5, 1.5, 1.5]) * dp), axis=1))
    assert np.allclose(off[face], [-dp, 0.0, 0.0], atol=1e-6)
    assert np.all(np.any((x + off < b_lo - 1e-6) | (x + off > b_hi + 1e-6), axis=1))  # every ghost in the water

    x, off = g["floor_box"]
    assert np.all(off[:, 2] >= -1e-6)  # nothing mirrored down into the floor
    bottom = x[:, 2] < dp
    assert np.all(np.abs(off[bottom, 2]) < 1e-6) and np.all(np.linalg.norm(off[bottom], axis=1) > 0.5 * dp)


def test_mesh_ghost_nodes_equal_the_primitive_box(tmp_path):
    """The mesh wall's ghost offsets (closest point of the surface, ``wp.Mesh`` query) of SPHERIC Test 2's box
    (scenes/meshes/spheric2_box.stl) equal the primitive box's for every particle whose nearest face is unique
    (at edges and corners the mesh mirrors through one face, the box through the edge or corner): within 1e-6 m."""
    from tests.conftest import SCENES

    box = dict(BOXES, domain={"min": [0.0, 0.0, -0.1], "max": [3.22, 1.0, 1.0]}, fluid_blocks=[], particle_spacing=0.02)
    lo, hi = [0.6635, 0.2985, 0.0], [0.8245, 0.7015, 0.161]
    box["boundaries"] = [{"type": "box", "min": lo, "max": hi, "name": "box"}]
    box["fluid_blocks"] = [{"min": [2.0, 0.0, 0.0], "max": [2.1, 0.1, 0.1]}]
    m, g = _ghosts(box, tmp_path)
    x, off_box = g["box"]
    mesh = dict(box, base_dir=None)
    mesh["boundaries"] = [{"type": "mesh", "file": str(SCENES / "meshes" / "spheric2_box.stl"), "name": "box"}]
    scene = load_scene({k: v for k, v in mesh.items() if k != "base_dir"}, base_dir=tmp_path)
    off_mesh = walls.ghost_offsets(scene, x, [["box", 0, len(x)]], m.dp, 2)
    dist = np.concatenate([x - np.array(lo), np.array(hi) - x], axis=1)
    srt = np.sort(dist, axis=1)
    unique = srt[:, 1] - srt[:, 0] > 1e-3 * m.dp
    assert unique.sum() > 0.5 * len(x)
    assert np.abs(off_mesh - off_box)[unique].max() < 1e-6


@pytest.mark.parametrize("boundary_model", ["dynamic", "adami", "mdbc"])
def test_a_jet_at_mach_0_1_stays_off_the_wall(boundary_model, device, tmp_path):
    """A 2D jet 0.04 m thick at u = 2 m/s, c0 = 10 u (Mach 0.1), no gravity, hits the tank's wall at x = 0 and
    spreads along it (0.04 s, sampled every 4 ms): no fluid particle crosses the wall's face (x > 0), none is lost,
    and none comes closer to a wall particle than the wall guard's contact distance 1.06 sqrt(2) dp / 2 = 0.75 dp
    (``kernels.corrections.GUARD``; without the guard Adami walls let the jet to 0.62 dp of a wall particle and
    0.12 dp of the face; measured with the guard: 1.20 dp dynamic, 0.755 dp Adami, 0.88 dp mDBC)."""
    from warp_sph.kernels.corrections import contact_distance

    u, dp = 2.0, 0.005
    jet = dict(
        POOL,
        particle_spacing=dp,
        gravity=[0.0, 0.0],
        solver={"sound_speed": 10.0 * u, "boundary_model": boundary_model},
        fluid_blocks=[{"min": [0.04, 0.08], "max": [0.12, 0.12], "velocity": [-u, 0.0]}],
        boundaries=[{"type": "tank", "min": [0.0, 0.0], "max": [0.2, 0.2], "open_top": False}],
    )
    sim = Simulation(load_scene(jet, base_dir=tmp_path), device=device)
    n0, closest, x_min = sim.n_fluid, np.inf, np.inf
    wall = sim.boundary()["position"]
    for k in range(1, 11):
        sim.advance_to(0.004 * k)
        x = sim.fluid()["position"]
        x_min = min(x_min, x[:, 0].min())
        closest = min(closest, np.sqrt(((x[:, None, :] - wall[None, :, :]) ** 2).sum(axis=-1)).min())
    print(f"{boundary_model}: closest {closest / dp:.3f} dp, x_min {x_min / dp:.3f} dp")
    assert len(sim.escaped) == 0 and len(sim.fluid()["position"]) == n0
    assert x_min > 0.0 and closest > contact_distance(2, dp) * (1.0 - 1e-4)


def test_still_tank_with_a_sharp_corner_with_mdbc_walls():
    """``scenes/hydrostatic_corner_2d.yaml`` at H/20 (dp = 0.02 m, h = 2 dp, mDBC walls): still water 0.4 m deep over a
    bed with a step 0.1 m high (English et al. 2022), its wall particles started at rho0 (not at their depth's
    density), so the walls' support comes from mDBC alone. Over 1.5-2 s the probes by the step's convex corner, its
    side, its top and its foot and one in open water read rho0 g (H - y) within 4 % (measured 0.5-2.1 %: the bulk's
    own excess, 1.5 % in the open water, the same at H/40 and H/80 and with Adami or dynamic walls), the water stays
    still (the fastest particle below 1.5 % of sqrt(g H), measured 0.7 %) and no fluid particle is inside the tank's
    walls or the step. Without the mDBC pass the walls stay at rho0 and the water leaks out at the tank's corner at
    0.19 s."""
    from warp_sph.probes import Probes
    from warp_sph.references import scene_file

    scene = load_scene(scene_file("hydrostatic_corner_2d"))
    scene.particle_spacing = 0.02
    sim = Simulation(scene, device="cpu")
    m = sim.model
    rho = m.rho.astype(np.float64).copy()
    rho[m.n_fluid :] = RHO0
    sim.state.upload(m.x.astype(np.float64), np.zeros((m.n, 3)), rho)
    probes = Probes(sim)
    samples = []
    for t in np.arange(0.05, 2.0 + 1e-9, 0.05):
        sim.advance_to(t)
        if t >= 1.5 - 1e-9:
            samples.append(probes.sample())
    value = dict(zip(probes.names, np.mean(samples, axis=0), strict=True))
    errors = [abs(value[p.name] / (RHO0 * G * (0.4 - p.point[1])) - 1.0) for p in scene.probes if p.type == "pressure"]
    print(", ".join(f"{e:.4f}" for e in errors), f"speed {value['max_velocity'] / np.sqrt(G * 0.4):.4f}")
    assert len(errors) == 5 and max(errors) < 0.04
    assert value["max_velocity"] < 0.015 * np.sqrt(G * 0.4)
    x = sim.fluid()["position"]
    assert np.all((x[:, 0] > 0.0) & (x[:, 0] < 0.4) & (x[:, 1] > 0.0))
    assert not np.any((x[:, 0] > 0.2) & (x[:, 1] < 0.1))


@pytest.mark.slow
@pytest.mark.parametrize("boundary_model", ["dynamic", "adami", "mdbc"])
def test_a_surge_thrown_against_the_lid_stays_in_the_tank(boundary_model, capsys):
    """``scenes/dam_break_lid_2d.yaml`` (dp = 5 mm, 1 s): the surge of a 0.2 m column meets a step 0.05 m high and
    is thrown against the closed tank's lid, then falls back. With each wall model no fluid particle leaves the
    tank (measured 0 with each; mDBC without the wall guard lost its first particle through the right wall at
    0.42 s and stopped at 0.56 s). At the scene's own walls (dynamic) the run does not warn about its sound speed;
    with Adami walls the slam against the lid compresses 1.1 % of the fluid by more than 3 % at 0.63 s, and the
    warning says so."""
    from tests.conftest import SCENES

    scene = load_scene(SCENES / "dam_break_lid_2d.yaml")
    scene_default = scene.solver.boundary_model
    scene.solver.boundary_model = boundary_model
    sim = Simulation(scene, device="cpu")
    sim.advance_to(1.0)
    assert len(sim.escaped) == 0 and sim.n_fluid == len(sim.fluid()["position"])
    if boundary_model == scene_default:
        assert "warning" not in capsys.readouterr().err
