"""End to end: the emulator and the runtime as real subprocesses over real UDP on 127.0.0.1."""

import json
import signal
import socket
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from gac_runtime.apps.procs import free_udp_port
from gac_runtime.transport import protocol as P

from conftest import ENV, start_emulator

REQUIRED = {"success", "ticks", "duration_s", "deadline_misses", "tick_compute_us", "wake_late_us", "stop_reason"}
def gac(*args):
    if args and args[0] == "run":  # each runtime on its own ephemeral gain-channel port
        args = ("run", "--gain-port", "0", *args[1:])
    return [sys.executable, "-m", "gac_runtime", *args]


def emulator_at(tmp_path, port, mode, *extra):
    return start_emulator("--log-json", str(tmp_path / "emu.jsonl"), "--mode", mode, "--port", str(port),
                          "--summary-json", str(tmp_path / "emu.json"), *extra, log_level="info")


class RawClient:
    """The gac protocol by hand, one datagram at a time: START, commands answering statuses, STOP."""

    def __init__(self, port):
        self.addr = ("127.0.0.1", port)
        self.s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.s.settimeout(5)

    def start(self):
        self.s.sendto(P.encode_start(), self.addr)
        return P.decode(self.s.recv(256))  # the session's first status

    def command(self, seq, flags=P.CommandFlags(0), reply=True):
        """Answer status ``seq`` with zero velocity; the next status (lockstep), or None."""
        self.s.sendto(P.encode_command(seq, [0] * 6, flags), self.addr)
        return P.decode(self.s.recv(256)) if reply else None

    def stop(self):
        self.s.sendto(P.encode_stop(), self.addr)


def events(path, name):
    return [e for e in map(json.loads, path.read_text().splitlines()) if e["event"] == name]


def test_lockstep_emulator_and_runtime_solve_default(tmp_path):
    port = free_udp_port()
    emu = emulator_at(tmp_path, port, "lockstep", "--sessions", "1")
    # lockstep: nothing moves while the link is quiet, so a wall-clock stall of this VM must not end the run
    run = subprocess.run(gac("run", "--port", str(port), "--pacing", "robot", "--quiet", "--stale-ticks", "625",
                             "--summary-json", str(tmp_path / "run.json")),
                         capture_output=True, text=True, timeout=120, env=ENV)
    emu.wait(timeout=20)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "INSERTED (success)" in run.stdout
    s = json.loads((tmp_path / "run.json").read_text())
    assert REQUIRED <= set(s) and s["success"] is True and s["stop_reason"] == "success"
    assert s["final_depth_m"] >= 0.016
    # each status from its arrival at the socket (the kernel's stamp) to its command: the tick and the wait before it
    assert set(s["reply_us"]) == {"p50", "p99", "max"}
    assert s["reply_us"]["p50"] >= s["tick_compute_us"]["p50"] and s["reply_us"]["max"] < 1e6
    e = json.loads((tmp_path / "emu.json").read_text())
    assert e["controller"]["commands_valid"] == s["ticks"] or e["controller"]["commands_valid"] >= s["ticks"] - 1
    assert e["controller"]["protective_stops"] == 0 and e["sessions_done"] == 1
    # every command, from the first at rest to the last, within the arm's acceleration and jerk limits
    assert e["controller"]["limit_violations"] == 0 and e["controller"]["jerk_violations"] == 0
    assert 0 < e["controller"]["peak_accel_ratio"] <= 1.0 and 0 < e["controller"]["peak_jerk_ratio"] <= 1.0


# Realtime fault tests keep the timeout under test at its default and raise the other side's: this VM now and
# then freezes a process for up to ~150 ms (benchmarks/loop_lateness.py), which would trip that side first.


def test_runtime_killed_mid_motion_trips_the_watchdog(tmp_path):
    port = free_udp_port()
    emu = emulator_at(tmp_path, port, "realtime")  # watchdog: the default 10 cycles
    run = subprocess.Popen(gac("run", "--port", str(port), "--stale-ticks", "50"),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    for line in run.stdout:  # wait until the arm is moving under control
        if line.startswith("t=") and float(line[2:7]) >= 0.4:
            break
    run.kill()
    run.wait()
    time.sleep(0.5)
    emu.send_signal(signal.SIGTERM)
    emu.wait(timeout=10)
    log = tmp_path / "emu.jsonl"
    stop = events(log, "emulator_watchdog_stop")
    assert len(stop) == 1
    cycles_without = stop[0]["cycle"] - stop[0]["last_valid_cycle"]
    assert cycles_without <= 10 + 1, stop[0]  # N = 10 cycles, +1 for the cycle the last command answered
    still = events(log, "emulator_standstill")
    assert still and still[0]["reason"] == "WATCHDOG"
    assert still[0]["cycle"] - stop[0]["cycle"] <= 10  # decelerated to standstill within 80 ms
    summary = json.loads((tmp_path / "emu.json").read_text())
    assert summary["controller"]["watchdog_stops"] == 1
    assert events(log, "emulator_exit")  # it logged its counters at exit


def test_emulator_killed_puts_the_runtime_in_fault(tmp_path):
    port = free_udp_port()
    emu = emulator_at(tmp_path, port, "realtime", "--watchdog-cycles", "50")  # the runtime's 10 ticks are under test
    run = subprocess.Popen(gac("run", "--port", str(port), "--summary-json", str(tmp_path / "run.json")),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    for line in run.stdout:
        if line.startswith("t=") and float(line[2:7]) >= 0.4:
            break
    emu.kill()
    t_kill = time.monotonic()
    out, err = run.communicate(timeout=10)
    elapsed = time.monotonic() - t_kill
    assert run.returncode == 3
    assert "fault: robot link lost: no new status for 10 ticks (80 ms)" in err
    assert elapsed < 2.0
    s = json.loads((tmp_path / "run.json").read_text())
    assert s["stop_reason"] == "stale_state" and s["success"] is False


def spray(targets, stop: threading.Event, counts):
    """Garbage, wrong versions, unknown types and a foreign START at both ports, ~1 kHz."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    wrong_version = struct.pack(">IIII6d", P.PacketType.COMMAND, 7, 0, 0, *([0.0] * 6))
    bad_status = struct.pack(">II", P.PacketType.STATUS, 2) + b"\0" * 172
    payloads = [b"\xde\xad\xbe\xef" * 5, wrong_version, bad_status, struct.pack(">II", 77, 1), b"x", P.encode_start()]
    i = 0
    while not stop.is_set():
        for t in targets:
            s.sendto(payloads[i % len(payloads)], t)
            counts[t] = counts.get(t, 0) + 1
        i += 1
        time.sleep(0.001)
    s.close()


@pytest.mark.serial  # it holds the loop's deadline misses under a flood to 5 %: not beside the parallel pass's load
def test_garbage_on_both_ports_is_counted_and_ignored(tmp_path):
    port, local = free_udp_port(), free_udp_port()
    # Garbage handling is what this test is about, so both link timeouts are raised to 400 ms (see above).
    emu = emulator_at(tmp_path, port, "realtime", "--sessions", "1", "--watchdog-cycles", "50")
    stop, counts = threading.Event(), {}
    th = threading.Thread(target=spray, args=([("127.0.0.1", port), ("127.0.0.1", local)], stop, counts), daemon=True)
    run = subprocess.Popen(gac("run", "--port", str(port), "--local-port", str(local), "--stale-ticks", "50",
                               "--summary-json", str(tmp_path / "run.json")),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        for line in run.stdout:  # spray once the runtime holds the session
            if line.startswith("t="):
                th.start()
                break
        run.communicate(timeout=60)
    finally:
        stop.set()
        if th.is_alive():
            th.join()
    emu.wait(timeout=10)
    assert run.returncode == 0
    s = json.loads((tmp_path / "run.json").read_text())
    assert s["success"]
    link = s["link"]
    assert link["foreign"] > 100
    assert link.get("foreign_VersionMismatchError", 0) > 0 and link.get("foreign_UnknownPacketTypeError", 0) > 0
    assert link.get("foreign_PacketLengthError", 0) > 0
    # the loop kept its rate: few overruns (this VM shows ~1-2 % scheduling stalls with no load at all)
    assert s["deadline_misses"] <= 0.05 * s["ticks"], s
    e = json.loads((tmp_path / "emu.json").read_text())
    rx = e["rx"]
    assert rx.get("VersionMismatchError", 0) > 0 and rx.get("UnknownPacketTypeError", 0) > 0 and rx.get("PacketLengthError", 0) > 0
    assert rx.get("start_refused_busy", 0) > 0  # the sprayer's START could not take the session over
    assert e["controller"]["protective_stops"] == 0 and e["controller"]["watchdog_stops"] == 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_sends_last_command_and_stop_then_exits_cleanly(tmp_path, sig):
    port = free_udp_port()
    emu = emulator_at(tmp_path, port, "realtime", "--sessions", "1")
    run = subprocess.Popen(gac("run", "--port", str(port), "--stale-ticks", "50", "--summary-json", str(tmp_path / "run.json")),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    for line in run.stdout:
        if line.startswith("t=") and float(line[2:7]) >= 0.4:
            break
    run.send_signal(sig)
    out, err = run.communicate(timeout=10)
    assert run.returncode == 128 + sig, err
    assert "Traceback" not in err
    emu.wait(timeout=10)  # it served its one session: the runtime ended it
    s = json.loads((tmp_path / "run.json").read_text())
    assert s["stop_reason"] == "signal" and signal.Signals(sig).name in s["message"]
    log = tmp_path / "emu.jsonl"
    closed = events(log, "emulator_session_closed")
    assert closed and closed[0]["why"] in ("last command", "stop packet")
    assert not events(log, "emulator_watchdog_stop")


def test_duplicate_start_does_not_restart_the_session(tmp_path):
    """START retries that cross the first status must not reset seq under the client (seen on a slow start)."""
    port = free_udp_port()
    emu = emulator_at(tmp_path, port, "lockstep", "--sessions", "1")
    c = RawClient(port)
    st = c.start()
    for _ in range(5):
        st = c.command(st.seq)
    c.s.sendto(P.encode_start(), c.addr)  # a late retry
    st2 = c.command(st.seq)
    assert st2.seq == st.seq + 1  # the same session went on
    c.command(st2.seq, P.CommandFlags.LAST, reply=False)
    c.stop()
    emu.wait(timeout=10)
    summary = json.loads((tmp_path / "emu.json").read_text())
    assert summary["rx"]["start_duplicate"] == 1 and summary["controller"]["sessions"] == 1


# ----------------------------------------------------------------------------- FANUC Stream Motion + ATI Net F/T


def start_sm_emulator(tmp_path, port, ft_port, mode, *extra):
    return emulator_at(tmp_path, port, mode, "--protocol", "stream-motion", "--ft", "rdt", "--ft-port", str(ft_port), *extra)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_stream_motion_and_netft_insert_the_peg_with_zero_limit_alarms(tmp_path, mode):
    port, ft_port = free_udp_port(), free_udp_port()
    # lockstep cannot be disturbed by wall-clock stalls; realtime keeps J519's cadence, with 200 ms link timeouts
    # (this VM freezes processes for up to ~150 ms now and then, see above)
    emu = start_sm_emulator(tmp_path, port, ft_port, mode, "--sessions", "1", "--watchdog-cycles", "25")
    run = subprocess.run(gac("run", "--link", "stream-motion", "--port", str(port), "--ft", "rdt", "--ft-port", str(ft_port),
                             "--pacing", "robot", "--quiet", "--stale-ticks", "625" if mode == "lockstep" else "25",
                             "--set", "link.ft.timeout_s=0.2", "--summary-json", str(tmp_path / "run.json")),
                         capture_output=True, text=True, timeout=120, env=ENV)
    emu.wait(timeout=20)
    assert run.returncode == 0, run.stdout + run.stderr
    s = json.loads((tmp_path / "run.json").read_text())
    assert s["success"] and s["link"]["ft_samples"] >= s["ticks"] - 5
    e = json.loads((tmp_path / "emu.json").read_text())
    assert e["protocol"] == "stream-motion" and e["alarms"] == 0 and e["sessions_done"] == 1
    assert 0 < e["peak_ratio"]["acceleration"] <= 1.0 and 0 < e["peak_ratio"]["jerk"] <= 1.0  # from the commanded positions
    assert e["netft"]["start_realtime"] >= 1  # the runtime started the box streaming (its STOP may come after the exit)
    closed = events(tmp_path / "emu.jsonl", "stream_motion_session_closed")
    assert closed and closed[0]["why"] == "stop packet"


def test_a_third_party_netft_client_streams_from_the_emulator(tmp_path):
    pynetft = pytest.importorskip("pynetft")
    ft_port = free_udp_port()
    emu = subprocess.Popen(gac("--log-level", "warning", "emulator", "--mode", "realtime", "--port", str(free_udp_port()),
                               "--ft", "rdt", "--ft-port", str(ft_port), "--duration", "20"),
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=ENV)
    try:
        assert "Net F/T box" in emu.stdout.readline()
        cal = pynetft.Calibration(1_000_000, 1_000_000, pynetft.ForceUnit("N"), pynetft.TorqueUnit("N-m"))
        client = pynetft.Client(pynetft.Config(sensor_host="127.0.0.1", rdt_port=ft_port, calibration_override=cal))
        client.start()
        try:
            assert client.wait_for_first_sample(5.0)
            time.sleep(0.5)
            sample = client.latest_sample()
            health = client.health()
        finally:
            client.stop()
    finally:
        emu.terminate()
        emu.wait(timeout=10)
    # the emulated sensor carries the tool's weight (0.5 kg + holder) along its axis, plus the configured bias
    assert sample.status == 0 and sample.rdt_sequence > 10  # it kept streaming for the half second
    f = np.array(sample.force, dtype=float)
    assert 3.0 < np.linalg.norm(f) < 12.0, sample  # the tool's weight on the sensor, in N
    assert health is not None


@pytest.mark.slow
def test_a_lost_stop_does_not_wedge_the_emulator(tmp_path):
    """A client that vanishes without LAST or STOP: after the watchdog stop and its expiry, a new client is served."""
    port = free_udp_port()
    emu = emulator_at(tmp_path, port, "realtime", "--sessions", "2", "--set", "controller.session_expiry_s=0.5")
    c = RawClient(port)
    c.command(c.start().seq, reply=False)
    c.s.close()  # gone: no LAST, no STOP
    time.sleep(1.2)  # the watchdog stops the arm (80 ms), the session expires (0.5 s)
    run = subprocess.run(gac("run", "--port", str(port), "--pacing", "robot", "--quiet", "--stale-ticks", "50",
                             "--summary-json", str(tmp_path / "run.json")), capture_output=True, text=True, timeout=60, env=ENV)
    emu.wait(timeout=20)
    assert run.returncode == 0, run.stdout + run.stderr
    closed = events(tmp_path / "emu.jsonl", "emulator_session_closed")
    assert closed[0]["why"].startswith("expired")


def test_a_start_from_the_same_client_after_a_lost_stop_opens_a_new_session(tmp_path):
    """Through a proxy every episode comes from one address: a START after a lost LAST/STOP is a new episode."""
    port = free_udp_port()
    emu = emulator_at(tmp_path, port, "lockstep", "--sessions", "2")
    c = RawClient(port)
    st = c.start()
    for _ in range(130):  # more than a second of commanded motion; then no LAST, no STOP
        st = c.command(st.seq)
    st2 = c.start()
    assert st2.seq == 0  # a new session, from its first status
    c.command(st2.seq, P.CommandFlags.LAST, reply=False)
    c.stop()
    emu.wait(timeout=10)
    summary = json.loads((tmp_path / "emu.json").read_text())
    assert summary["rx"]["start_restarts_session"] == 1 and summary["controller"]["sessions"] == 2
