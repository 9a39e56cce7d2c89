"""The seams: a scheme and an exporter registered from outside the package run through the same scene keys,
command line and writer as the built-in ones, without editing the solver or the writer."""

import json

import numpy as np
import pytest
import warp as wp

from tests.test_cli_api import TINY, _set, _write
from warp_sph import registry
from warp_sph.cli import main
from warp_sph.io.exporters import Exporter
from warp_sph.io.output import OutputWriter
from warp_sph.scene import SceneError, load_scene
from warp_sph.schemes.base import Scheme
from warp_sph.simulation import Simulation
from warp_sph.state import State


@wp.kernel
def _fall(x: wp.array[wp.vec3], v: wp.array[wp.vec3], ids: wp.array[int], n_fluid: int, g: wp.vec3, dt: float):
    i = wp.tid()
    if ids[i] < n_fluid:
        x[i] = x[i] + dt * v[i] + (0.5 * dt * dt) * g
        v[i] = v[i] + dt * g


class Ballistic(Scheme):
    """A minimal scheme: fluid particles fall freely (no pressure, no walls), at a fixed step."""

    def new_state(self):
        return State(self.n, self.device)

    def prepare(self, state):
        pass

    def step(self, state_in, state_out, dt):
        if state_out is not state_in:
            for name, arr in state_in.arrays().items():
                wp.copy(state_out.arrays()[name], arr)
        g = wp.vec3(*self.model.gravity.tolist())
        wp.launch(
            _fall,
            self.n_active,
            inputs=[state_out.x, state_out.v, state_out.ids, self.n_fluid, g, dt],
            device=self.device,
        )

    def stable_dt(self):
        return 1.0e-3

    def stats(self):
        return {"falls": 1}


class CsvExporter(Exporter):
    """A minimal exporter: one CSV of fluid positions per frame, and the summary it was closed with."""

    def write_frame(self, time, fields):
        np.savetxt(
            self.directory / f"{self.info.name}_{self.frame:04d}.csv",
            fields["position"],
            delimiter=",",
            header=f"t = {time}",
        )
        self.frame += 1

    def close(self, summary):
        (self.directory / "csv_summary.json").write_text(json.dumps(summary))


@pytest.fixture
def registered():
    registry.register_scheme("ballistic", Ballistic)
    registry.register_exporter("csv", CsvExporter)
    yield
    del registry.SCHEMES["ballistic"], registry.EXPORTERS["csv"]


def test_registered_scheme_runs_through_the_simulation(registered, tmp_path):
    """solver.scheme: ballistic picks the registered class; fluid falls as x0 + g t^2 / 2 (exact for this
    scheme's update), walls stay, the summary names the scheme and carries its stats."""
    data = _set(TINY, "solver", dict(TINY["solver"], scheme="ballistic"))
    sim = Simulation(load_scene(data, base_dir=tmp_path), device="cpu")
    assert isinstance(sim.scheme, Ballistic)
    y0 = sim.fluid()["position"][:, 1].copy()
    b0 = sim.boundary()["position"].copy()
    sim.advance_to(0.02)
    np.testing.assert_allclose(sim.fluid()["position"][:, 1], y0 - 0.5 * 9.81 * 0.02**2, atol=1e-6)
    np.testing.assert_array_equal(sim.boundary()["position"], b0)
    summary = sim.summary()
    assert summary["scheme"] == "ballistic" and summary["falls"] == 1


def test_unregistered_scheme_is_refused_with_the_registered_names(tmp_path):
    with pytest.raises(SceneError, match=r"solver.scheme: must be one of wcsph, dfsph, got 'ballistic'"):
        load_scene(_set(TINY, "solver", dict(TINY["solver"], scheme="ballistic")), base_dir=tmp_path)


def test_registered_exporter_through_scene_cli_and_writer(registered, tmp_path, capsys):
    """output.formats: [csv] and --format csv both reach the registered exporter through the one writer."""
    sim = Simulation(load_scene(_set(TINY, "output.formats", ["csv"]), base_dir=tmp_path), device="cpu")
    writer = OutputWriter(tmp_path / "api", sim.scene.output.formats, sim.run_info())
    sim.run(0.04, on_frame=lambda s, k: writer.write_frame(s.time, s.fluid()))
    writer.close(sim.summary())
    assert sorted(p.name for p in (tmp_path / "api").glob("*.csv")) == [f"tiny_cli_{k:04d}.csv" for k in range(3)]
    assert json.loads((tmp_path / "api" / "csv_summary.json").read_text())["steps"] == sim.steps
    scene = _write(tmp_path, _set(TINY, "time.end", 0.02))
    assert main([str(scene), "--device", "cpu", "--format", "csv", "--out", str(tmp_path / "cli"), "--quiet"]) == 0
    assert len(list((tmp_path / "cli").glob("tiny_cli_*.csv"))) == 2
