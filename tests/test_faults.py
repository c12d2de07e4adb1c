"""Fault injection between `gac run` and `gac emulator` (realtime, over the gac protocol and over Stream Motion): loss,
jitter, duplication, reordering, bit flips, a blackout, an emulator restart. Each run ends in success or in a named safe fault, no
process hangs, and no joint's commanded or executed velocity steps by more than its acceleration limit allows."""

import json
import subprocess
import sys
import time

import pytest

from gac_runtime.apps.faultproxy import FaultProxy, Faults
from gac_runtime.apps.procs import free_udp_port
from gac_runtime.control.stop import FAULT_REASONS

from conftest import ENV, start_emulator

SAFE = set(FAULT_REASONS) | {"success"}


def realtime_emulator(tmp_path, port, name="emu", *extra):
    return start_emulator("--mode", "realtime", "--port", str(port), "--watchdog-cycles", "25", "--summary-json",
                          str(tmp_path / f"{name}.json"), *extra, log_level="warning")


def run(tmp_path, port, *extra, timeout=60):
    return subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "error", "run", "--port", str(port), "--quiet",
                           "--no-gain-channel", "--stale-ticks", "25", "--summary-json", str(tmp_path / "run.json"), *extra],
                          capture_output=True, text=True, timeout=timeout, env=ENV)


def check_limits(c: dict) -> None:
    tol = 1e-9  # float rounding of a step taken exactly at the limit (1.0000000000000002), not a step beyond it
    assert c["peak_accel_ratio"] <= 1.0 + tol and c["peak_applied_accel_ratio"] <= 1.0 + tol, c


def faulty_run(tmp_path, faults: Faults, emu_extra=(), run_extra=()) -> tuple[dict, dict]:
    """`gac run` through a fault proxy to a one-session emulator; the run's and the emulator's summaries, checked for
    a safe end (no traceback, a named stop reason, its exit code) and for the acceleration limits."""
    port = free_udp_port()
    emu = realtime_emulator(tmp_path, port, "emu", *emu_extra, "--sessions", "1")
    proxy = FaultProxy(("127.0.0.1", port), faults)
    proxy.start()
    try:
        r = run(tmp_path, proxy.address[1], *run_extra)
    finally:
        time.sleep(0.3)
        emu.terminate()
        emu.wait(timeout=10)
        proxy.stop()
    assert "Traceback" not in r.stderr, r.stderr
    s = json.loads((tmp_path / "run.json").read_text())
    assert s["stop_reason"] in SAFE, s
    assert r.returncode == (0 if s["success"] else 3 if s["stop_reason"] in FAULT_REASONS else 1)
    e = json.loads((tmp_path / "emu.json").read_text())
    if e.get("protocol") == "stream-motion":  # what the arm was sent is the position stream the J519 check judged
        if e["alarms"] == 0:  # an alarm stops the arm for a command beyond the tables (a flipped bit: no checksum)
            assert max(e["peak_ratio"].values()) <= 1.0 + 1e-9, e
        else:
            assert s["stop_reason"] == "robot_error", (s, e)
    # and what the servo was asked for: over J519, the controller's reference through missed and late commands; over
    # the gac link, the commands it applied, stale ones in order included. (Jerk there is counted, not asserted: a late
    # answer on a busy host can still show the controller a jerk past its limit; docs/faults.md)
    assert e["controller"]["limit_violations"] == 0, e
    check_limits(e["controller"])
    return s, e


SCENARIOS = {
    "loss 1%": Faults(loss=0.01, seed=1),
    "loss 5%": Faults(loss=0.05, seed=2),
    "loss 20%": Faults(loss=0.20, seed=3),
    "jitter 0-3 ms": Faults(jitter_s=0.003, seed=4),
    "jitter 0-10 ms": Faults(jitter_s=0.010, seed=9),  # each way: round trips beyond the 8 ms cycle, stale commands
    "duplication 10%": Faults(duplicate=0.10, seed=5),
    "reordering 10%": Faults(reorder=0.10, seed=6),
    "bit flips 5%": Faults(bitflip=0.05, seed=7),
    "blackout 0.4 s": Faults(blackout=(1.5, 0.4), seed=8),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_a_faulty_link_ends_in_success_or_a_named_safe_fault(tmp_path, name):
    s, e = faulty_run(tmp_path, SCENARIOS[name])
    if name.startswith("bit flips"):
        assert s["link"].get("ChecksumError", 0) > 0  # corrupted statuses were caught, not believed
        assert e["rx"].get("ChecksumError", 0) > 0
    if name.startswith("blackout"):
        assert s["stop_reason"] in ("stale_state", "robot_watchdog_stop"), s
    if name in ("loss 1%", "jitter 0-3 ms", "duplication 10%", "reordering 10%", "bit flips 5%"):
        assert s["success"], s


@pytest.mark.slow
@pytest.mark.parametrize("protocol", ["gac", "stream-motion"])
def test_an_emulator_restart_is_a_new_session_not_a_hang(tmp_path, protocol):
    port = free_udp_port()
    sm = ("--protocol", "stream-motion", "--ft", "status") if protocol == "stream-motion" else ()
    emu = realtime_emulator(tmp_path, port, "emu1", *sm)
    link = ("--link", "stream-motion", "--ft", "status") if protocol == "stream-motion" else ()
    runner = subprocess.Popen([sys.executable, "-m", "gac_runtime", "--log-level", "error", "run", "--port", str(port), *link,
                               "--no-gain-channel", "--stale-ticks", "25", "--summary-json", str(tmp_path / "run.json")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    for line in runner.stdout:
        if line.startswith("t=") and float(line[2:7]) >= 0.5:
            break
    emu.kill()  # the robot goes away mid-motion, and comes back on the same port
    emu.wait()
    emu2 = realtime_emulator(tmp_path, port, "emu2", *sm, "--duration", "3")
    out, err = runner.communicate(timeout=20)
    emu2.wait(timeout=10)  # it ends by itself (a signal before its loop starts would skip the summary)
    s = json.loads((tmp_path / "run.json").read_text())
    assert runner.returncode == 3 and s["stop_reason"] == "stale_state", (s, err)
    c = json.loads((tmp_path / "emu2.json").read_text())["controller"]
    assert c["sessions"] == 0  # the restarted robot did not take the old stream as a session


SM_SCENARIOS = {  # the same faults over Stream Motion (J519 has no checksum: a flipped bit is caught by the
    # codec's size/version checks, the status plausibility check, or the controller's limit check -- an alarm)
    "loss 1%": Faults(loss=0.01, seed=11),
    "loss 5%": Faults(loss=0.05, seed=12),
    "loss 20%": Faults(loss=0.20, seed=13),
    "jitter 0-10 ms": Faults(jitter_s=0.010, seed=19),  # most commands miss their cycle: the controller coasts
    "duplication 10%": Faults(duplicate=0.10, seed=15),
    "reordering 10%": Faults(reorder=0.10, seed=16),
    "bit flips 5%": Faults(bitflip=0.05, seed=17),
    "blackout 0.4 s": Faults(blackout=(1.5, 0.4), seed=18),
}


@pytest.mark.slow
@pytest.mark.parametrize("faults", list(SM_SCENARIOS.values()), ids=list(SM_SCENARIOS))
def test_a_faulty_stream_motion_link_ends_in_success_or_a_named_safe_fault(tmp_path, request, faults):
    name = request.node.callspec.id
    s, _ = faulty_run(tmp_path, faults, emu_extra=("--protocol", "stream-motion", "--ft", "status"),
                      run_extra=("--link", "stream-motion", "--ft", "status"))
    if name.startswith("blackout"):
        # silence, or the controller's watchdog (J519 reports it as an error) when the stream resumes
        assert s["stop_reason"] in ("stale_state", "robot_error"), s
    if name in ("duplication 10%", "reordering 10%"):
        assert s["success"], s
    if name.startswith("jitter"):  # ~80 % of commands miss their cycle: the controller coasts, the runtime stops
        assert s["stop_reason"] == "link_degraded", s
        assert s["link"]["commands_not_taken"] > 12, s
    if name.startswith(("loss 1", "loss 5")):
        assert s["success"], s
