"""The runtime loop on the in-process robot: success, schedule, safety stops, signals, the send contract."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gac_runtime.common.config import ConfigError, load
from gac_runtime.core.limits import scale_to_limits as limit_velocity
from gac_runtime.robots.sim import SimRobot, SimRobotConfig
from gac_runtime.runtime import LinkConfig, RunConfig, Runtime, SafetyConfig, WorkspaceConfig, make_robot
from gac_runtime.control.task import load_task

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
REQUIRED = {"success", "ticks", "duration_s", "deadline_misses", "tick_compute_us", "wake_late_us", "stop_reason"}


@pytest.fixture(scope="module")
def base_cfg():
    cfg = load(CONFIGS / "runtime.yaml", RunConfig)
    return replace(cfg, link=LinkConfig(kind="sim"), loop=replace(cfg.loop, pacing="robot"),
                   gain_channel=replace(cfg.gain_channel, port=0))


def run(cfg, seed=0, progress=None, task="default"):
    cfg = replace(cfg, task=task, link=LinkConfig(kind="sim", sim=SimRobotConfig(seed=seed)))
    t = load_task(task)
    robot = make_robot(cfg, t)
    rt = Runtime(cfg, robot, t, progress=progress)
    return rt, robot, rt.run()


def test_gac_inserts_the_peg_on_default(base_cfg):
    phases = []
    rt, robot, s = run(base_cfg, seed=1, progress=lambda p: phases.append(p.phase))
    assert s.success and s.stop_reason == "success", s.message
    assert s.final_depth_m >= 0.016 and s.final_lateral_m <= 0.001
    assert REQUIRED <= set(s.to_dict())
    assert set(s.tick_compute_us) == {"p50", "p99", "max"}
    # the schedule went approach -> insert, never back
    assert phases[0] == "approach" and phases[-1] == "insert"
    assert "approach" not in phases[phases.index("insert"):]
    # the stream was ended: last command, session over
    assert not robot.controller.active
    assert robot.controller.counters.protective_stops == 0


def test_runtime_force_limit_stops_the_arm(base_cfg):
    cfg = replace(base_cfg, safety=replace(base_cfg.safety, max_force_n=0.2))  # the peg touches the rim at ~0.5 N
    rt, robot, s = run(cfg, seed=2)
    assert not s.success and s.stop_reason == "force_limit"
    assert "over the limit 0.2 N" in s.message


def test_workspace_violation_stops(base_cfg):
    cfg = replace(base_cfg, safety=SafetyConfig(workspace=WorkspaceConfig(min=(0.15, -0.5, 0.4), max=(0.9, 0.5, 0.9))))
    rt, robot, s = run(cfg)
    assert s.stop_reason == "workspace" and "left the workspace box" in s.message


def test_signal_ends_the_run_cleanly(base_cfg):
    holder = {}

    def progress(p):
        if p.t > 0.4:
            holder["rt"].request_stop()

    cfg = replace(base_cfg, task="default")
    t = load_task("default")
    robot = make_robot(replace(cfg, link=LinkConfig(kind="sim")), t)
    rt = Runtime(cfg, robot, t, progress=progress)
    holder["rt"] = rt
    s = rt.run()
    assert s.stop_reason == "signal" and "SIGINT" in s.message
    assert not robot.controller.active  # last command + stop were sent


def test_time_limit(base_cfg):
    t = load_task("default")
    short = replace(t.cfg, time_limit_s=0.3)
    from gac_runtime.control.task import Task

    task = Task(short)
    robot = make_robot(base_cfg, task)
    s = Runtime(base_cfg, robot, task).run()
    assert s.stop_reason == "time_limit" and not s.success


def test_send_returns_what_was_sent_after_limits(robot):
    from gac_runtime.emulator.config import EmulatorConfig

    # a robot built with speed limits only (no limiter): the step from rest is sent; the emulated controller is told
    # to take steps here (by default it refuses them: tests/test_emulator_controller.py)
    sim = SimRobot(robot, SimRobotConfig(emulator=EmulatorConfig(refuse_beyond_limits=False)))
    sim.qdot_max = np.array(robot.qdot_max) * 0.1
    with sim:
        state = sim.connect()
        want = np.array(robot.qdot_max) * np.array([0.3, 0.05, 0, 0, 0, 0])
        sent = sim.send_velocity(state.seq, want)
        assert np.allclose(sent, want / 3.0)
        assert np.allclose(sim.controller.qdot_cmd, sent)
    assert not sim.is_connected and not sim.controller.active
    bad, scale = limit_velocity([np.nan, 0, 0, 0, 0, 0], np.ones(6))
    assert scale == 0.0 and not bad.any()


def test_the_period_has_one_home(tmp_path):
    """controller.period_s is the period; a second one under loop: is refused, not checked for equality."""
    import yaml

    d = yaml.safe_load((CONFIGS / "runtime.yaml").read_text())
    d["loop"]["period_s"] = 0.004
    p = tmp_path / "r.yaml"
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(ConfigError, match=r"loop.period_s: unknown key"):
        load(p, RunConfig)


def test_shipped_configs_are_valid():
    from gac_runtime.emulator.server import EmulatorProcessConfig

    load(CONFIGS / "runtime.yaml", RunConfig)
    load(CONFIGS / "emulator.yaml", EmulatorProcessConfig)


@pytest.mark.parametrize("period", [0.004, 0.001])
def test_the_loop_runs_at_shorter_periods(base_cfg, period):
    """The same task at 4 ms and 1 ms: config, law, F/T zeroing and schedule all scale with the period."""
    from gac_runtime.emulator.controller import EmulatorConfig

    stale = max(10, int(round(0.08 / period)))
    cfg = replace(
        base_cfg,
        controller=replace(base_cfg.controller, period_s=period),
        loop=replace(base_cfg.loop, stale_ticks=stale),
        link=LinkConfig(kind="sim", sim=SimRobotConfig(emulator=EmulatorConfig(cycle_s=period, watchdog_cycles=stale))),
    )
    t = load_task("default")
    s = Runtime(cfg, make_robot(cfg, t), t).run()
    assert s.success, s.message
    assert s.ticks * period == pytest.approx(s.duration_s)


def test_an_unreachable_hole_is_refused_before_anything_moves(tmp_path):
    import subprocess
    import sys

    far = tmp_path / "far.yaml"
    far.write_text("name: far\nhole:\n  pose: {position: [2.0, 0.0, 0.3], rpy_deg: [0, 0, 0]}\n"
                   "goal: {position: [0, 0, -0.04], rpy_deg: [0, 180, 0]}\nstart:\n  offset: {position: [0, 0, -0.1]}\n")
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "error", "run", "--link", "sim", "--task", str(far),
                        "--quiet", "--no-gain-channel", "--summary-json", str(tmp_path / "s.json")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 3 and "Traceback" not in r.stderr
    assert "task far: out of reach" in r.stderr
    import json

    s = json.loads((tmp_path / "s.json").read_text())
    assert s["stop_reason"] == "preflight" and s["ticks"] == 0


def test_the_gain_channel_is_read_between_ticks_never_between_a_status_and_its_command(monkeypatch):
    """A tick runs from its status to its command with nothing else in between: the gain channel's datagrams are read
    after each command has left (and once before the first status), and what they carry applies from the next tick."""
    from gac_runtime.model.registry import get_robot
    from gac_runtime.robots.replay import ReplayRobot
    from gac_runtime.runtime import load_run_config
    from gac_runtime.runtime.gain_server import GainServer
    from gac_runtime.transport.gain_client import GainClient

    events = []

    class Logged(ReplayRobot):
        def _read_state(self, *a, **k):
            state = super()._read_state(*a, **k)
            events.append("read" if state is not None else "none")
            return state

        def _send(self, seq, qdot, last):
            events.append("send")
            super()._send(seq, qdot, last)

    poll = GainServer.poll
    monkeypatch.setattr(GainServer, "poll", lambda self, now: (events.append("poll"), poll(self, now))[1])
    cfg = load_run_config(task="default", overrides={"loop.pacing": "robot", "gain_channel.port": 0})
    rec = dict(np.load(Path(__file__).parent / "data" / "replay" / "default_gac.npz"))
    rt = Runtime(cfg, Logged(np.array(get_robot(cfg.robot.model).qdot_max) * cfg.controller.joint_speed_scale, rec, keep=False))
    client = GainClient("127.0.0.1", rt.open_gain_channel().address[1])
    try:
        client.set([700.0, 700.0, 300.0], [120.0, 120.0, 120.0], persist=True)  # waits in the socket for the first read
        s = rt.run()
    finally:
        client.close()
        rt.close()
    assert s.ticks > 100 and events.count("poll") >= s.ticks
    after_read = [events[i + 1] for i, e in enumerate(events[:-1]) if e == "read"]
    assert after_read and set(after_read) == {"send"}  # a status is answered before anything else happens
    assert rt.arbiter.source == "udp" and rt.arbiter.gains_this_episode == 1  # and the gain was read and applied


def test_the_summary_carries_the_gain_channels_counters(base_cfg):
    """Issue 24.15: --summary-json had no gain-channel counters at all."""
    from gac_runtime.transport import gain_protocol as GP

    rt, robot, s = run(base_cfg, seed=1)
    d = s.to_dict()
    assert set(d["gain_channel"]) == set(GP.COUNTER_NAMES + GP.COUNTER_NAMES_V3)
    assert all(isinstance(v, int) for v in d["gain_channel"].values())


@pytest.mark.parametrize("law", ["gac", "gic"])
def test_a_latched_stop_ends_the_sim_session_once_the_arm_stands(law):
    """The emulator's own protective stop latches (the runtime's last command is ignored): the in-process link ends the
    session as soon as the arm is at rest (the servo's command zero; torque-driven, the joints still), not after a
    second of braking cycles."""
    from gac_runtime.runtime import load_run_config
    from gac_runtime.runtime.config import torque_overrides

    overrides = {"controller.law": law, "loop.pacing": "robot", "gain_channel.enabled": False, "link.kind": "sim",
                 "link.sim.seed": 2, "link.sim.emulator.force_limit_n": 0.3}  # below the runtime's: the emulator stops
    if law == "gic":
        overrides = {**torque_overrides(), **overrides}
    cfg = load_run_config(task="default", overrides=overrides)
    t = load_task("default")
    robot = make_robot(cfg, t)
    s = Runtime(cfg, robot, t).run()
    c = robot.controller
    assert s.stop_reason == "robot_protective_stop" and c.counters.protective_stops == 1
    assert not c.active and not c.qdot_cmd.any()
    if law == "gic":
        assert float(np.abs(c.physics.qdot).max()) < 1e-3
    assert c.counters.cycles - s.ticks * round(cfg.controller.period_s / c.cfg.cycle_s) < 400  # 1000 more before


def test_the_garbage_collector_is_held_off_where_a_clock_waits_and_not_in_lockstep(base_cfg, monkeypatch):
    """loop.disable_gc: off through an episode on a link with its own clock (here a replayed one), on through the
    in-process sim's lockstep episodes (a study's trials), and on again after either."""
    import gc

    from gac_runtime.model.registry import get_robot
    from gac_runtime.robots.replay import ReplayRobot

    seen = []

    class Logged(ReplayRobot):
        def _read_state(self, *a, **k):
            seen.append(gc.isenabled())
            return super()._read_state(*a, **k)

    cfg = replace(base_cfg, task="default")
    rec = dict(np.load(Path(__file__).parent / "data" / "replay" / "default_gac.npz"))
    Runtime(cfg, Logged(np.array(get_robot(cfg.robot.model).qdot_max) * cfg.controller.joint_speed_scale, rec)).run()
    assert len(seen) > 100 and not any(seen) and gc.isenabled()
    seen.clear()
    read = SimRobot._read_state
    monkeypatch.setattr(SimRobot, "_read_state", lambda self, *a, **k: (seen.append(gc.isenabled()), read(self, *a, **k))[1])
    rt, robot, s = run(cfg, seed=1)
    assert s.success and len(seen) > 100 and all(seen) and gc.isenabled()


def test_an_exception_in_a_tick_stops_the_arm_and_ends_as_a_named_fault_with_its_recording_closed(tmp_path, monkeypatch):
    """A bug in the runtime's own tick mid-motion: the arm is stopped (the session ended, the arm standing), the
    episode ends as ``internal_error`` (a fault: exit 3) with its summary, and the recording carries that outcome."""
    from gac_runtime.control.step import ControlStep
    from gac_runtime.data.dataset import read_episode
    from gac_runtime.runtime import load_run_config

    cfg = load_run_config(None, {"link.kind": "sim", "loop.pacing": "robot", "gain_channel.enabled": False,
                                 "record.dir": str(tmp_path), "record.auto": True})
    task = load_task("default")
    robot = make_robot(cfg, task)
    rt = Runtime(cfg, robot, task)
    control, calls, moving = ControlStep.control, [], []

    def buggy(self, state, t, now):
        calls.append(t)
        if len(calls) == 60:
            moving.append(float(np.abs(state.qdot).max()))
            raise ZeroDivisionError("float division by zero")
        return control(self, state, t, now)

    monkeypatch.setattr(ControlStep, "control", buggy)
    s = rt.run()
    assert s.stop_reason == "internal_error" and s.stop_reason.is_fault and not s.success
    assert s.message == f"internal error in tick {s.ticks}: ZeroDivisionError: float division by zero"
    assert moving[0] > 0.01  # the arm was moving when the tick failed
    c = robot.controller
    assert not c.active and float(np.abs(c.physics.qdot).max()) < 0.1 * moving[0]  # the stream ended, the arm stopped
    assert c.counters.protective_stops == 0
    (rec,) = tmp_path.rglob("*.gacrec")
    ep = read_episode(rec)
    assert ep.outcome["stop_reason"] == "internal_error" and ep.outcome["success"] is False


def test_a_link_error_mid_motion_ends_as_robot_error_with_its_summary(base_cfg, monkeypatch):
    """A link whose library raises mid-motion (libfranka's "UDP receive: Timeout" as pylibfranka raises it, the link's
    RobotError): the episode ends as ``robot_error`` with that message and its summary, no exception escapes."""
    from gac_runtime.robots.base import RobotError

    t = load_task("default")
    robot = make_robot(base_cfg, t)
    send, n = SimRobot._send, []

    def failing(self, seq, qdot, last):
        n.append(seq)
        if len(n) == 100 and not last:
            raise RobotError("the robot at 127.0.0.1: UDP receive: Timeout")
        return send(self, seq, qdot, last)

    monkeypatch.setattr(SimRobot, "_send", failing)
    s = Runtime(base_cfg, robot, t).run()
    assert s.stop_reason == "robot_error" and s.stop_reason.is_fault
    assert s.message == "the robot at 127.0.0.1: UDP receive: Timeout"
