"""Who holds the robot (issue 24, items 5 and 8): a session is its opener's until it stops or expires; a refused
START is retried within the link's timeout; the emulator survives its own packets sent back to it."""

import json
import socket
import subprocess
import time

import pytest

from gac_runtime.apps.procs import free_udp_port
from gac_runtime.transport import protocol as P
from gac_runtime.transport import stream_motion as S

from conftest import ENV
from test_e2e import emulator_at, gac


def test_a_busy_packet_from_its_own_client_is_counted_and_the_emulator_goes_on(tmp_path):
    """It crashed ('Busy' object has no attribute 'seq') and wrote no summary."""
    port = free_udp_port()
    emu = emulator_at(tmp_path, port, "realtime", "--sessions", "1")
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.settimeout(2.0)
    try:
        s.sendto(P.encode_start(), ("127.0.0.1", port))
        s.recv(1024)
        for pkt in (P.encode_busy(), P.encode_busy(2), bytes(P.encode_busy())[:12]):
            s.sendto(pkt, ("127.0.0.1", port))
        time.sleep(0.1)
        s.sendto(P.encode_stop(), ("127.0.0.1", port))
        emu.wait(timeout=10)
    finally:
        s.close()
        if emu.poll() is None:
            emu.kill()
    assert emu.returncode == 0
    e = json.loads((tmp_path / "emu.json").read_text())
    assert e["rx"].get("unexpected_busy", 0) >= 2 and e["sessions_done"] == 1


@pytest.mark.slow
@pytest.mark.parametrize("link", ["gac", "stream-motion"])
def test_a_robot_held_by_a_silent_stranger_is_taken_once_its_session_expires(tmp_path, link, emulator):
    """A stranger's START holds the idle robot and never commands: the runtime's START is refused (BUSY over the gac
    link, no answer over J519), retried within the link's timeout, and the run inserts once the stranger's session
    expires (the watchdog's stop, then 5 s without a command)."""
    port = free_udp_port()
    emu = emulator("--mode", "realtime", "--protocol", link, *(("--ft", "status") if link == "stream-motion" else ()),
                   "--port", str(port), "--set", "controller.session_expiry_s=5",  # longer than the runtime's start on a busy host
                   "--summary-json", str(tmp_path / "emu.json"), log_level="warning")
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.settimeout(2.0)
    try:
        stranger.sendto(P.encode_start() if link == "gac" else S.encode_start(4), ("127.0.0.1", port))
        stranger.recv(1024)  # it holds the session now
        t0 = time.monotonic()
        ft = ("--ft", "status") if link == "stream-motion" else ()
        run = subprocess.run(gac("run", "--link", link, *ft, "--port", str(port), "--quiet", "--no-gain-channel", "--stale-ticks",
                                 "25", "--set", f"link.{'gac' if link == 'gac' else 'stream_motion'}.connect_timeout_s=9",
                                 "--summary-json", str(tmp_path / "run.json")),
                             capture_output=True, text=True, timeout=90, env=ENV)
    finally:
        stranger.close()
        emu.terminate()
        emu.wait(timeout=10)
    s = json.loads((tmp_path / "run.json").read_text())
    assert run.returncode == 0 and s["success"], (s["stop_reason"], s["message"], run.stderr[-400:])
    if link == "gac":
        assert s["link"]["starts_refused_busy"] >= 1
    assert time.monotonic() - t0 > 5.0  # it had to wait the stranger out


@pytest.mark.slow
def test_a_robot_that_stays_busy_ends_the_run_in_one_line(tmp_path):
    """A stranger that keeps commanding holds the session for good: the runtime says so when its timeout is up."""
    port = free_udp_port()
    emu = emulator_at(tmp_path, port, "realtime")
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.settimeout(2.0)
    import threading

    stop = threading.Event()

    def hold():
        stranger.sendto(P.encode_start(), ("127.0.0.1", port))
        while not stop.is_set():
            try:
                st = P.decode(stranger.recv(1024))
            except (TimeoutError, OSError):
                continue
            if isinstance(st, P.Status):
                stranger.sendto(P.encode_command(st.seq, (0.0,) * 6), ("127.0.0.1", port))

    th = threading.Thread(target=hold, daemon=True)
    th.start()
    try:
        time.sleep(0.3)
        run = subprocess.run(gac("run", "--port", str(port), "--quiet", "--no-gain-channel", "--set",
                                 "link.gac.connect_timeout_s=1.5"), capture_output=True, text=True, timeout=60, env=ENV)
    finally:
        stop.set()
        th.join(3)
        stranger.close()
        emu.terminate()
        emu.wait(timeout=10)
    assert run.returncode == 3 and "Traceback" not in run.stderr
    assert "stayed busy for 1.5 s" in run.stderr, run.stderr[-500:]


def test_ctrl_c_while_waiting_for_a_status_ends_the_run_at_once(tmp_path):
    """Issue 24.10: with a long stale limit a SIGINT was deferred until the limit was up (10 s here, 30 s in the issue)."""
    import signal

    port = free_udp_port()
    emu = emulator_at(tmp_path, port, "realtime", "--sessions", "1")
    run = subprocess.Popen(gac("run", "--port", str(port), "--no-gain-channel", "--stale-ticks", "1250",
                               "--summary-json", str(tmp_path / "run.json")),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        for line in run.stdout:
            if line.startswith("t=") and float(line[2:7]) >= 0.3:
                break
        emu.send_signal(signal.SIGSTOP)  # the robot goes silent: the runtime waits for its next status
        time.sleep(0.5)
        t0 = time.monotonic()
        run.send_signal(signal.SIGINT)
        out, err = run.communicate(timeout=20)
        took = time.monotonic() - t0
    finally:
        emu.send_signal(signal.SIGCONT)
        emu.terminate()
        emu.wait(timeout=10)
        if run.poll() is None:
            run.kill()
    s = json.loads((tmp_path / "run.json").read_text())
    assert s["stop_reason"] == "signal" and "Traceback" not in err, (s["stop_reason"], err[-300:])
    assert took < 3.0, took  # the stop itself may wait for the silent robot a little (its stop's own timeouts)
