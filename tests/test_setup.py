"""Setting up a cell on the emulated arm: `gac teach` and `gac ft-calibrate`, and resets between episodes."""

import json

import numpy as np
import pytest
import yaml

from gac_runtime.control.task import Task, TaskConfig, load_task
from gac_runtime.common.config import from_dict

from conftest import gac as run_gac


def gac(*args, timeout=120, cwd=None):
    return run_gac(*args, timeout=timeout, log_level="warning", cwd=cwd)


def test_teach_puts_the_hole_where_the_peg_is(tmp_path):
    out = tmp_path / "mine.yaml"
    r = gac("teach", "--link", "sim", "--seed", "2", "--from", "case1", "--depth-m", "0.016", "--out", str(out))
    assert r.returncode == 0, r.stderr
    taught = Task(from_dict(TaskConfig, yaml.safe_load(out.read_text())))
    assert taught.name == "mine" and taught.cfg.goal == load_task("case1").cfg.goal  # the rest of the task kept
    # the arm still stands where it was taught: with a new session of the same seed, it is 16 mm in, on the axis
    from gac_runtime.robots.sim import SimRobot, SimRobotConfig
    from gac_runtime.robots import LRMATE200ID7L

    robot = SimRobot(LRMATE200ID7L, SimRobotConfig(seed=2), load_task("default"))
    st = robot.connect()
    from gac_runtime.model.kinematics import Kinematics

    depth, lateral = taught.insertion(Kinematics(LRMATE200ID7L).forward(st.q))
    assert depth == pytest.approx(0.016, abs=2e-4) and lateral < 2e-4, (depth, lateral)  # the servo sags under gravity as it holds
    assert gac("teach", "--link", "sim", "--out", str(out)).returncode == 2  # never overwrites a task file


def test_ft_calibrate_identifies_mass_and_centre_of_mass_through_bias_and_noise(tmp_path):
    out, js = tmp_path / "cell.yaml", tmp_path / "calib.json"
    r = gac("ft-calibrate", "--link", "sim", "--set", "link.sim.emulator.ft.bias=[0.8, -0.5, 1.2, 0.02, -0.01, 0.03]",
            "--set", "link.sim.emulator.ft.noise_force_n=0.05", "--set", "link.sim.emulator.ft.noise_torque_nm=0.002",
            "--out", str(out), "--summary-json", str(js))
    assert r.returncode == 0, r.stderr
    res = json.loads(js.read_text())
    from gac_runtime.emulator.controller import EmulatedController
    from gac_runtime.robots import LRMATE200ID7L

    ph = EmulatedController(LRMATE200ID7L).physics  # the emulated tool: what MuJoCo's model says hangs on the sensor
    true_mass = float(ph.model.body_subtreemass[ph.tool_body])
    assert res["tool_mass_kg"] == pytest.approx(true_mass, rel=0.01)
    np.testing.assert_allclose(res["tool_com_m"], [0.0, 0.0, 0.030], atol=1e-3)
    np.testing.assert_allclose(res["bias"], [0.8, -0.5, 1.2, 0.02, -0.01, 0.03], atol=0.02)
    written = yaml.safe_load(out.read_text())
    assert written["ft"]["tool_mass_kg"] == pytest.approx(true_mass, rel=0.01)
    assert gac("config", "check", str(out)).returncode == 0  # a valid runtime config


def test_episodes_with_reset_moves_stay_within_the_limits(tmp_path, emulator):
    """The emulated arm stays where each episode left it; the runtime retracts and moves it to the next start."""
    from gac_runtime.apps.procs import free_udp_port

    port = free_udp_port()
    emu = emulator("--mode", "lockstep", "--port", str(port), "--sessions", "2", "--set", "controller.reset=move",
                   "--summary-json", str(tmp_path / "emu.json"), log_level="warning", stderr=None)
    r = gac("run", "--port", str(port), "--episodes", "2", "--set", "episode.reset=move", "--no-gain-channel", "--quiet",
            "--stale-ticks", "625", "--summary-json", str(tmp_path / "run.json"))
    emu.wait(timeout=30)
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((tmp_path / "run.json").read_text())
    assert [e["success"] for e in s["episodes"]] == [True, True]
    c = json.loads((tmp_path / "emu.json").read_text())["controller"]
    assert c["limit_violations"] == 0 and c["peak_accel_ratio"] <= 1.0 and c["peak_jerk_ratio"] <= 1.0
    assert c["sessions"] == 2 and c["protective_stops"] == 0
