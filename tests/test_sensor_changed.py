"""A sensor that changed under the runtime (issue 24, item 1): one foreign RDT 'set software bias' once made the arm
wander (421 mm from the hole in 13 s) or press (0.6 -> 12.4 N) with no stop. Now the F/T guard (control/ft.py) stops
safely: a reading that falls to zero where the unloaded tool reads more, or a measured force that pushes the tool along
itself through free space."""

import json
import socket
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest

from gac_runtime.apps.procs import free_udp_port
from gac_runtime.control.ft import FtGuardConfig
from gac_runtime.control.task import load_task
from gac_runtime.robots.sim import SimRobotConfig
from gac_runtime.runtime import LinkConfig, Runtime, load_run_config, make_robot
from gac_runtime.transport import netft as N


def sim_run(when, change, guard=True, task="default", seed=1):
    """An in-process episode; ``change(controller)`` once, on the first control tick for which ``when(t, r)`` holds."""
    cfg = load_run_config(overrides={"link.kind": "sim", "loop.pacing": "robot", "gain_channel.enabled": False})
    cfg = replace(cfg, link=LinkConfig(kind="sim", sim=SimRobotConfig(seed=seed)),
                  ft=replace(cfg.ft, guard=FtGuardConfig(enabled=guard)))
    t = load_task(task)
    robot = make_robot(cfg, t)
    seen = {"at": None, "p": None, "ticks": 0, "force_after": 0.0}

    def on_tick(time_s, state, r, qdot):
        seen["ticks"] += 1
        if seen["at"] is not None:
            seen["force_after"] = max(seen["force_after"], r.force)
        if seen["at"] is None and when(time_s, r):
            seen["at"], seen["p"] = seen["ticks"], robot.controller.physics.site_pose(robot.controller.physics.tool_site)[:3, 3].copy()
            change(robot.controller)

    rt = Runtime(cfg, robot, t, on_tick=on_tick)
    s = rt.run()
    p_end = robot.controller.physics.site_pose(robot.controller.physics.tool_site)[:3, 3]
    return s, seen, float(np.linalg.norm(p_end - seen["p"])) if seen["p"] is not None else None


def creeping(axis: int, step_n: float = 0.05, ticks: int = 120):
    """A change that makes the box's offset rise ``step_n`` a cycle on ``axis`` for ``ticks`` cycles (a drift)."""
    rise = {"n": 0}

    def creep(c):
        rise["n"] = 0

        def sense(orig=c.sense):  # each cycle's reading, whichever way the link reads it
            if rise["n"] < ticks:
                rise["n"] += 1
                c._bias = c._bias + step_n * np.eye(6)[axis]
            return orig()
        c.sense = sense

    return creep


def box_bias(c):
    """What 0x0042 does to the box: every later reading less the one now."""
    c._bias = c._bias - c.last_wrench


@pytest.mark.parametrize("phase", ["free space", "inserting"])
def test_a_box_zeroed_under_the_runtime_stops_it_at_once(phase):
    when = (lambda t, r: t >= 0.4) if phase == "free space" else (lambda t, r: r.depth >= 0.004)
    s, seen, moved = sim_run(when, box_bias)
    assert seen["at"] is not None
    assert s.stop_reason == "ft_fault" and "zeroed under the runtime" in s.message, s.message
    assert seen["ticks"] - seen["at"] <= 2 and moved < 0.002  # stopped within a few ticks, the tool where it was


def test_without_the_guard_the_same_bias_goes_unnoticed():
    """The defect the guard closes: in free space the runtime then reads the tool's weight as a contact and runs on."""
    s, seen, moved = sim_run(lambda t, r: t >= 0.4, box_bias, guard=False)
    assert s.stop_reason != "ft_fault" and seen["force_after"] > 5.0, (s.stop_reason, seen)


def test_a_load_that_creeps_in_is_caught_when_it_pushes_the_tool_through_free_space():
    """No zero jump: an offset rising 0.05 N a tick to 6 N along the tool's axis, the approach's soft one (K_z 12.6
    N/m). The tool moves along it; the work check stops it before the creep is done."""
    creep = creeping(2)
    s, seen, moved = sim_run(lambda t, r: t >= 0.4, creep)
    assert s.stop_reason == "ft_fault" and "of work on the tool" in s.message, s.message
    assert seen["ticks"] - seen["at"] < 120 and moved < 0.03, (seen, moved)  # before the creep reached its 6 N
    s, seen, moved = sim_run(lambda t, r: t >= 0.4, creep, guard=False)
    assert s.stop_reason != "ft_fault" and seen["force_after"] > 5.0, (s.stop_reason, seen)  # unguarded: unnoticed


def test_a_phantom_on_a_stiff_axis_is_bounded_by_the_laws_spring():
    """What the work check lets pass, by design: the same creep across the axis (K_x 1000 N/m) holds the tool
    F/K = 6 mm off and does F^2/K = 0.0175 J of work, under the 0.021 J a passive contact may give back; no drift."""
    creep = creeping(0)
    s, seen, moved = sim_run(lambda t, r: t >= 0.4, creep)
    assert s.stop_reason != "ft_fault" and moved < 0.1, (s.stop_reason, moved)


@pytest.mark.parametrize("task,seed", [("default", 1), ("default", 2), ("case1", 3), ("case2", 4)])
def test_real_insertions_never_trip_the_guard(task, seed):
    s, _, _ = sim_run(lambda t, r: False, lambda c: None, task=task, seed=seed)
    assert s.success, (task, seed, s.stop_reason, s.message)


@pytest.mark.slow
@pytest.mark.parametrize("link", ["gac", "stream-motion"])
def test_a_foreign_set_software_bias_over_rdt_ends_the_run_in_a_safe_stop(tmp_path, link, emulator):
    """Two processes and the real packet: a third socket sends 0x0042 to the emulated Net F/T box mid-run."""
    port, ft_port = free_udp_port(), free_udp_port()
    emu = emulator("--mode", "realtime", "--protocol", link, "--port", str(port), "--ft", "rdt", "--ft-port", str(ft_port),
                   "--sessions", "1", "--summary-json", str(tmp_path / "emu.json"), stderr=subprocess.PIPE)
    run = subprocess.Popen([sys.executable, "-m", "gac_runtime", "--log-level", "error", "run", "--link", link, "--port", str(port),
                            "--ft", "rdt", "--ft-port", str(ft_port), "--quiet", "--no-gain-channel", "--stale-ticks", "25",
                            "--summary-json", str(tmp_path / "run.json")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(4.0)  # the runtime started, zeroed its bias and is on its way to the hole
        attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        attacker.sendto(N.encode_request(N.Command.SET_SOFTWARE_BIAS), ("127.0.0.1", ft_port))
        attacker.close()
        out, err = run.communicate(timeout=60)
    finally:
        run.kill()
        emu.terminate()
        emu.wait(10)
    s = json.loads((tmp_path / "run.json").read_text())
    assert "Traceback" not in err
    assert s["stop_reason"] == "ft_fault" and "zeroed under the runtime" in s["message"], s
    assert run.returncode == 3


def test_the_compiled_guard_and_its_reference_agree_on_every_tick():
    """core.kernels.ft_guard_step against FtGuard's numpy path: the same verdicts and work on a random stream that
    holds steady, drifts, pushes and falls to zero."""
    from gac_runtime.control.ft import FtConfig, FtProcessor
    from gac_runtime.robots import LRMATE200ID7L

    rng = np.random.default_rng(7)
    fast, ref = (FtProcessor(FtConfig(), LRMATE200ID7L, np.eye(4), 0.008, fast=f) for f in (True, False))
    assert fast.guard.fast and not ref.guard.fast
    g = np.eye(4)
    verdicts = set()
    for k in range(3000):
        if k % 400 == 0:
            g = np.eye(4)
            for ft in (fast, ref):
                ft.reset()
        raw = rng.normal(size=6) * (0.01 if k % 97 == 5 else 3.0)  # now and then a reading at zero
        T_e = np.r_[rng.normal(size=3) * 4.0, rng.normal(size=3)]
        g = g.copy()
        g[:3, 3] += T_e[:3] * 1e-4 * (1 if k % 3 else -1)
        a, b = fast.guard.check(raw, T_e, g), ref.guard.check(raw, T_e, g)
        assert a == b, (k, a, b)
        assert fast.guard.work == pytest.approx(ref.guard.work, rel=1e-12, abs=1e-15)
        verdicts.add(None if a is None else a[:16])
    assert len(verdicts) == 3  # none, zeroed, pushed: each path taken


def test_a_box_whose_sample_counter_goes_back_is_a_fault():
    """The box's own sequence (issue 24.1): a restarted box (ft_sequence back to its start) zeroes itself anew."""
    from gac_runtime.emulator.netft_server import NetFtServer, NetFtServerConfig
    from gac_runtime.model.state import RobotState, RobotStatus
    from gac_runtime.robots.netft import FtLinkConfig, NetFtSensor

    box = NetFtServer(NetFtServerConfig(port=0), lambda: np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3]))
    sensor = NetFtSensor(FtLinkConfig(source="rdt", port=box.address[1]))
    import threading

    stop = threading.Event()

    def serve():
        while not stop.is_set():
            box.poll()
            box.publish()
            time.sleep(0.004)

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        sensor.start()
        state = RobotState(seq=1, time_s=0.0, status=RobotStatus(), q=np.zeros(6), qdot=np.zeros(6), wrench=np.zeros(6),
                           received_ns=0)
        for _ in range(5):
            time.sleep(0.01)
            sensor.fill(state, 0.008)
        assert state.sensor_fault is None
        box.ft_seq = 0  # the box restarts: its counter starts again
        time.sleep(0.02)
        sensor.fill(state, 0.008)
        assert state.sensor_fault is not None and "sample counter went back" in state.sensor_fault
    finally:
        stop.set()
        th.join(2)
        sensor.stop()
        box.close()
