"""Polling ends (`gac emulator --spin`, `link.gac.spin_s`): in lockstep the same cycles as without; in real time the
cycle's command polled for after each status, with the runtime rehearsing its tick until the status is in."""

import json
import subprocess
import sys

import numpy as np
import pytest
import structlog.testing

from gac_runtime.apps.procs import free_udp_port
from gac_runtime.common import log
from gac_runtime.robots import LRMATE200ID7L as robot
from gac_runtime.robots.gac import GacRobot, GacRobotConfig

from conftest import start_emulator


def lockstep_run(spin_s: float, cycles: int = 300) -> tuple[np.ndarray, np.ndarray, dict]:
    """``cycles`` commands through a lockstep emulator: the last status's q, the first's, the link's counters."""
    log.configure("error")
    port = free_udp_port()
    emu = start_emulator("--mode", "lockstep", "--port", str(port), "--sessions", "1", "--seed", "3", "--spin", str(spin_s))
    try:
        r = GacRobot(np.array(robot.qdot_max), GacRobotConfig(robot_port=port, connect_timeout_s=10, spin_s=spin_s))
        s = r.connect()
        q0 = s.q.copy()
        qdot = np.array([0.05, -0.03, 0.02, 0.0, 0.04, 0.0])
        for i in range(cycles):
            r.send_velocity(s.seq, qdot if (i // 100) % 2 == 0 else -qdot)
            s = r.read_state(2.0)
            assert s is not None, f"no status after cycle {i}"
        q = s.q.copy()
        counters = r.counters()
        r.stop()
        r.disconnect()
        assert emu.wait(timeout=10) == 0
        return q, q0, counters
    finally:
        if emu.poll() is None:
            emu.kill()


def test_polling_ends_give_the_same_cycles_as_sleeping_ones():
    q_sleep, q0, c_sleep = lockstep_run(0.0)
    q_spin, q0_spin, c_spin = lockstep_run(0.0005)
    np.testing.assert_array_equal(q0_spin, q0)  # the same seeded start
    assert np.abs(q_sleep - q0).max() > 0.01  # the arm moved
    np.testing.assert_array_equal(q_spin, q_sleep)  # lockstep: a cycle per command, whoever waits how
    assert c_spin["status"] == c_sleep["status"] and c_spin.get("stale_status", 0) == 0


def test_a_spin_out_of_range_is_one_line():
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "emulator", "--mode", "lockstep", "--spin", "5"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    assert "spin_s" in r.stderr and "0..1 s" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_a_spin_where_nothing_polls_is_one_line():
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "emulator", "--protocol", "stream-motion", "--spin", "0.001"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert "spin_s" in r.stderr and "gac protocol" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


@pytest.mark.serial  # loop timing: a busy neighbour would starve the rehearsals whatever the code does
def test_a_realtime_emulator_polling_for_a_runtime_that_rehearses_until_the_status_comes(tmp_path):
    port = free_udp_port()
    emu = start_emulator("--mode", "realtime", "--port", str(port), "--sessions", "1", "--spin", "0.002", "--summary-json",
                         str(tmp_path / "emu.json"))
    try:
        r = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "error", "run", "--port", str(port), "--quiet",
                            "--no-gain-channel", "--summary-json", str(tmp_path / "run.json"), "--set", "loop.rehearse_s=0.004",
                            "--set", "loop.rehearse_repeat=true"], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr[-500:]
        assert emu.wait(timeout=20) == 0
    finally:
        if emu.poll() is None:
            emu.kill()
    run, em = json.loads((tmp_path / "run.json").read_text()), json.loads((tmp_path / "emu.json").read_text())
    assert run["success"] and run["ticks"] > 200
    # again and again in each wait, not once: a 4 ms window holds three rehearsals of up to 1.3 ms each (a busy CI host
    # took 0.43 ms a rehearsal; the tuned 1.2 ms window there held only 2.8 of them, too close to the bound to tell)
    assert run["link"]["rehearsals"] > 3 * run["ticks"]
    assert em["rx"]["command"] >= run["ticks"] and em["rx"].get("foreign_command", 0) == 0
    assert em["rx"]["command"] == run["link"]["tx_commands"]  # the rehearsals (send path included) sent nothing
    # a status that came mid-rehearsal ended it there (RehearsalCut): the tick ran at once, not after the rehearsal
    assert run["link"]["rehearsals_cut"] > 0
    # How many replies came late is the host's, not the code's: with three busy loops on this 2-core VM every mode
    # missed 31-42 of ~410 (rehearse_repeat at 4 ms 33, rehearsing once 42, 1.2 ms 31), and CI's serial pass once
    # 17; on a quiet host 1. It is measured in benchmarks/tick_full.py (missed_each), not bounded here.


@pytest.mark.serial  # loop timing, as above
def test_a_rehearsal_that_fails_ends_the_rehearsals_not_the_run(monkeypatch):
    from gac_runtime.control.task import load_task
    from gac_runtime.runtime import Runtime, load_run_config, make_robot

    port = free_udp_port()
    emu = start_emulator("--mode", "realtime", "--port", str(port), "--sessions", "1")
    try:
        cfg = load_run_config(overrides={"link.gac.robot_port": port, "gain_channel.enabled": False,
                                         "loop.rehearse_repeat": True})
        task = load_task(cfg.task)
        rt = Runtime(cfg, make_robot(cfg, task), task)
        calls = []

        def broken(state, t, now, interrupted=None):
            calls.append(state.seq)
            if len(calls) == 50:
                raise np.linalg.LinAlgError("SVD did not converge")  # e.g. a J_b of non-finite numbers

        monkeypatch.setattr(rt.step, "rehearse", broken)
        log.configure("info", console=False)  # an earlier test in this process may have raised the level past warnings
        with structlog.testing.capture_logs() as events:
            s = rt.run()
        rt.close()
        assert emu.wait(timeout=20) == 0
    finally:
        if emu.poll() is None:
            emu.kill()
    assert s.success, s.message
    assert len(calls) == 50  # none after the failure
    failed = [e for e in events if e["event"] == "rehearsal_failed"]
    assert len(failed) == 1 and "LinAlgError" in failed[0]["error"]
