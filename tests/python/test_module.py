"""The Python module against the engine and the CLI (issue 18). Run by ctest with Debian's
/usr/bin/python3 -m pytest and PYTHONPATH=build/python.
- a configuration round trip and the same one-line errors as the file (ConfigError, a ValueError);
- the same state_hash from Python as from the CLI, on every backend;
- the state arrays are views of the engine's memory (no copy) and outlive nothing they need;
- writing a velocity changes the trajectory as the physics says: a free grain moves v dt per step;
- callback cadence; checkpoint and resume give the uninterrupted run's hash; bad input raises;
- a steered simulation's outputs (open_output/close_output) equal the CLI's for the same steps;
  a guard failure keeps the failing state; read_trace / read_summary."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import grainflow

SRC = os.environ.get("GRAINFLOW_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
CLI = os.environ.get("GRAINFLOW_BINARY", "grainflow")
SAMPLE = os.path.join(SRC, "samples", "brazil_nut.toml")
FREE = {"simulation": {"integrator": "verlet", "steps": 10}, "particles": {"count": 1},
        "box": {"bottom": False, "left": False, "right": False}, "gravity": {"vector": [0.0, 0.0]}}


def test_config_round_trip_and_errors():
    c = grainflow.Config.from_toml(SAMPLE)
    c.set("material.kn", 2000)
    text = c.to_toml()
    assert "kn = 2000.0" in text
    again = grainflow.Config.from_dict({"material": {"kn": 2000.0}, "particles": {"count": 5}})
    assert "kn = 2000.0" in again.to_toml()
    with pytest.raises(grainflow.ConfigError) as e:
        c.set("material.kn", -1)
    assert "key 'material.kn' = -1: must be > 0" in str(e.value)
    assert isinstance(e.value, ValueError)
    with pytest.raises(grainflow.ConfigError, match=r"unknown key \(did you mean simulation.steps\?\)"):
        grainflow.Config.from_dict({"simulation": {"stepz": 3}, "particles": {"count": 1}})
    with pytest.raises(grainflow.ConfigError):
        grainflow.Config.from_toml(os.path.join(SRC, "does-not-exist.toml"))
    assert "kn = 2000.0" in c.to_toml()  # a refused set changes nothing


@pytest.mark.parametrize("backend", ["serial", "tbb", "openmp"])
def test_same_hash_as_the_cli(tmp_path, backend):
    over = ["output.vtk=false", 'parallel.backend="%s"' % backend, "parallel.threads=%d" % (1 if backend == "serial" else 2)]
    sim = grainflow.Simulation(grainflow.Config.from_toml(SAMPLE, over))
    sim.run(1500)
    out = tmp_path / "cli"
    args = [CLI, "run", SAMPLE, "--out", str(out), "--steps", "1500", "--quiet"]
    for o in over:
        args += ["--set", o]
    subprocess.run(args, check=True)
    assert sim.state_hash() == json.load(open(out / "summary.json"))["state_hash"]
    assert sim.step_count == 1500 and sim.time == pytest.approx(1500 * sim.dt)


def test_views_are_the_engines_memory():
    sim = grainflow.Simulation(grainflow.Config.from_toml(SAMPLE, ["output.vtk=false"]))
    x = sim.positions
    assert x.shape == (2501, 2) and x.dtype == np.float64
    assert sim.positions.__array_interface__["data"][0] == x.__array_interface__["data"][0]  # one buffer, no copy
    before = x.copy()
    sim.step()
    sim.step()  # (Verlet's first drift uses the start acceleration, zero before any force)
    assert not np.array_equal(x, before)  # the view follows the engine
    assert sim.radii.shape == (2501,) and not sim.radii.flags.writeable
    assert sim.angular_velocities.shape == (2501,)
    assert sim.forces.shape == (2501, 2)
    assert list(sim.ids[:3]) == [0, 1, 2]
    c = sim.contacts()
    assert c["pairs"].shape[1] == 2 and len(c["normal_force"]) == c["pairs"].shape[0]
    del sim
    assert np.isfinite(x).all()  # the view keeps its simulation alive


def test_a_kicked_free_grain_moves_v_dt_per_step():
    cfg = grainflow.Config.from_dict(FREE)
    sim = grainflow.Simulation(cfg, positions=np.array([[5.0, 5.0]]), radii=np.array([1.0]))
    sim.velocities[0] = [0.25, -0.5]  # a kick through the view
    x0 = sim.positions[0].copy()
    sim.run(100)
    assert np.allclose(sim.positions[0] - x0, np.array([0.25, -0.5]) * 100 * sim.dt, rtol=1e-12, atol=0)


def test_callback_cadence():
    sim = grainflow.Simulation(grainflow.Config.from_dict(FREE), positions=np.array([[1.0, 1.0]]), radii=np.array([0.5]))
    seen = []
    sim.run(1000, every=250, callback=lambda s: seen.append(s.step_count))
    assert seen == [250, 500, 750, 1000]


def test_checkpoint_and_resume(tmp_path):
    cfg = grainflow.Config.from_toml(SAMPLE, ["output.vtk=false"])
    straight = grainflow.Simulation(cfg)
    straight.run(600)
    first = grainflow.Simulation(cfg)
    first.run(300)
    first.checkpoint(str(tmp_path))
    resumed = grainflow.Simulation.resume(str(tmp_path))
    assert resumed.step_count == 300
    resumed.run(300)
    assert resumed.state_hash() == straight.state_hash()


def test_bad_input_raises_and_the_interpreter_survives():
    cfg = grainflow.Config.from_dict(FREE)
    with pytest.raises(grainflow.ConfigError, match=r"positions must have shape \(n, 2\)"):
        grainflow.Simulation(cfg, positions=np.zeros((2, 3)), radii=np.ones(2))
    with pytest.raises(grainflow.ConfigError, match=r"radii\[0\]"):
        grainflow.Simulation(cfg, positions=np.zeros((1, 2)), radii=np.array([-1.0]))
    with pytest.raises(grainflow.ConfigError):
        grainflow.Config.from_dict({"particles": {"count": object()}})
    with pytest.raises(grainflow.Error):
        grainflow.Simulation.resume("/nonexistent-run-dir")
    # A run-time guard: a grain thrown through the floor of a closed box.
    guard = grainflow.Config.from_dict({"simulation": {"integrator": "verlet", "dt": 0.5, "allow_large_dt": True},
                                        "particles": {"count": 1}, "box": {"width": 10.0, "height": 10.0},
                                        "gravity": {"vector": [0.0, -1e6]}})
    sim = grainflow.Simulation(guard)
    with pytest.raises(grainflow.Error):
        sim.run(100)
    with pytest.raises(RuntimeError, match="stopped at a run-time guard"):
        sim.step()  # says it is no longer usable
    with pytest.raises(ValueError):
        sim.run(-1)


def test_run_and_resume_write_the_clis_files(tmp_path):
    cfg = grainflow.Config.from_toml(SAMPLE, ["output.vtk=false", "output.checkpoint_every=200"])
    cfg.set("simulation.steps", 400)
    assert grainflow.run(cfg, str(tmp_path / "py")) == 0
    out = tmp_path / "cli"
    subprocess.run([CLI, "run", SAMPLE, "--out", str(out), "--steps", "400", "--quiet", "--set", "output.vtk=false",
                    "--set", "output.checkpoint_every=200"], check=True)
    s_py = json.load(open(tmp_path / "py" / "summary.json"))
    s_cli = json.load(open(out / "summary.json"))
    assert s_py["state_hash"] == s_cli["state_hash"]
    for name in ("trace.csv", "config.toml", "final_state.csv", "checkpoint-000000000400.gfc"):
        assert (tmp_path / "py" / name).exists(), name
    assert grainflow.resume(str(tmp_path / "py"), steps=100) == 0
    assert json.load(open(tmp_path / "py" / "summary.json"))["steps"] == 500
    with pytest.raises(grainflow.ConfigError, match="holds the files of another run"):
        grainflow.run(cfg, str(tmp_path / "py"))


def test_a_steered_simulation_writes_the_clis_outputs(tmp_path):
    """open_output / close_output around a Python loop of run() and step() calls writes what the CLI
    writes for the same steps: the same trace rows and strobe rows, frames at the same steps, the
    same checkpoints, final state and state_hash."""
    over = ["output.checkpoint_every=200", "output.every=100", "simulation.trace_every=50",
            "particles.count=300", "box.width=30.0", "shaking.start_steps=100", "shaking.period=0",
            "shaking.period_steps=150"]
    cfg = grainflow.Config.from_toml(SAMPLE, over)
    sim = grainflow.Simulation(cfg)
    with sim:
        sim.open_output(str(tmp_path / "py"))
        seen = []
        sim.run(300, every=100, callback=lambda s: seen.append(s.step_count))
        for _ in range(100):
            sim.step()
    assert seen == [100, 200, 300]
    out = tmp_path / "cli"
    cmd = [CLI, "run", SAMPLE, "--out", str(out), "--steps", "400", "--quiet"]
    for o in over:
        cmd += ["--set", o]
    subprocess.run(cmd, check=True)
    s_py = json.load(open(tmp_path / "py" / "summary.json"))
    s_cli = json.load(open(out / "summary.json"))
    assert s_py["state_hash"] == s_cli["state_hash"] == sim.state_hash()
    assert s_py["steps"] == 400 and s_py["status"] == "ok"

    def rows(path):  # without the run id line, which names each run
        return [line for line in open(path) if not line.startswith("#")]

    for name in ("trace.csv", "strobe.csv"):
        assert rows(tmp_path / "py" / name) == rows(out / name), name
    for name in ("final_state.csv", "strobe_field.csv", "checkpoint-000000000400.gfc", "checkpoint-000000000200.gfc"):
        assert (tmp_path / "py" / name).exists(), name
    assert open(tmp_path / "py" / "final_state.csv").read() == open(out / "final_state.csv").read()
    frames = lambda d: sorted(p.name for p in (d / "grains").iterdir())  # noqa: E731
    assert frames(tmp_path / "py") == frames(out)
    # The directory is the CLI's: resume continues it, and another run is refused.
    subprocess.run([CLI, "resume", str(tmp_path / "py"), "--steps", "50", "--quiet"], check=True)
    assert json.load(open(tmp_path / "py" / "summary.json"))["steps"] == 450
    sim2 = grainflow.Simulation(cfg)
    with pytest.raises(grainflow.ConfigError, match="holds the files of another run"):
        sim2.open_output(str(tmp_path / "py"))


def test_a_guard_failure_while_writing_outputs_keeps_the_failing_state(tmp_path):
    """A steered run whose grains blow up raises, writes summary.json with status failed and the
    failing state under failed/, and the object says it stopped."""
    cfg = grainflow.Config.from_dict({"simulation": {"steps": 100, "integrator": "verlet", "max_overlap": 0.5},
                                      "particles": {"count": 2}, "box": {"width": 20.0, "height": 40.0},
                                      "output": {"vtk": False}})
    sim = grainflow.Simulation(cfg)
    sim.open_output(str(tmp_path / "run"))
    sim.velocities[0, :] = [0.0, -1e6]  # straight through the floor
    with pytest.raises(grainflow.Error):
        sim.run(10)
    s = json.load(open(tmp_path / "run" / "summary.json"))
    assert s["status"].startswith("failed")
    assert any((tmp_path / "run" / "failed").iterdir())
    with pytest.raises(RuntimeError, match="stopped at a run-time guard"):
        sim.step()


def test_trace_and_summary_as_python_objects(tmp_path):
    """read_trace gives every column as an array (one row per trace_every steps, '#' skipped);
    read_summary the JSON; strobe.csv reads the same way."""
    cfg = grainflow.Config.from_toml(SAMPLE, ["particles.count=300", "box.width=30.0", "output.vtk=false",
                                              "simulation.trace_every=50", "shaking.start_steps=100",
                                              "shaking.period=0", "shaking.period_steps=150"])
    sim = grainflow.Simulation(cfg)
    with sim:
        sim.open_output(str(tmp_path / "r"))
        sim.run(400)
    t = grainflow.read_trace(str(tmp_path / "r"))
    assert list(t["step"]) == list(range(0, 401, 50))
    assert t["kinetic_energy"].dtype == np.float64 and t["intruder_height"].shape == (9,)
    s = grainflow.read_summary(str(tmp_path / "r"))
    assert s["state_hash"] == sim.state_hash() and s["steps"] == 400
    st = grainflow.read_trace(str(tmp_path / "r" / "strobe.csv"))
    assert list(st["cycle"]) == list(range(len(st["cycle"]))) and len(st["cycle"]) >= 2
    with pytest.raises(grainflow.Error, match="cannot open"):
        grainflow.read_trace(str(tmp_path / "missing.csv"))
