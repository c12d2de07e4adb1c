"""The teleop tuner, driven through its input layer against a real runtime process over UDP."""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gac_runtime.common.config import load
from gac_runtime.data.dataset import Dataset
from gac_runtime.transport.gain_client import GainClient
from gac_runtime.core.mapping import PAPER_MAPPING
from gac_runtime.apps.procs import free_udp_port
from conftest import ENV, start_hover_runtime
from gac_runtime.apps.teleop import TeleopConfig, TeleopModel
from gac_runtime.transport import gain_protocol as GP

pytestmark = pytest.mark.serial  # a terminal tuner against a live runtime, waits in wall-clock time: run alone, after the parallel pass (make test)

CONFIGS = Path(__file__).resolve().parents[1] / "configs"



@pytest.fixture
def runtime(tmp_path):
    proc, port, rec = start_hover_runtime(tmp_path)
    yield port, rec
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=20)


def settle(model, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        model.tick()
        time.sleep(0.02)


def wait_for(model, pred, timeout=10.0):
    """Tick the tuner until pred(telemetry) holds (a loaded machine may lag; no fixed sleep is assumed)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        model.tick()
        if model.telemetry is not None and pred(model.telemetry):
            return model.telemetry
        time.sleep(0.02)
    raise AssertionError("condition not reached; screen:\n" + "\n".join(model.lines()))


def test_keys_change_applied_gains_and_recording(runtime):
    port, rec_dir = runtime
    cfg = load(CONFIGS / "teleop.yaml", TeleopConfig)
    with GainClient("127.0.0.1", port) as c:
        m = TeleopModel(c, PAPER_MAPPING, cfg)
        t0 = wait_for(m, lambda t: t.source == "base")
        applied = np.array(t0.kp + t0.kr)
        assert not np.allclose(applied, PAPER_MAPPING.gains(np.zeros(6)))  # the schedule's gains are not h(0)
        np.testing.assert_allclose(m.requested, applied)  # issue 12: the tuner starts from the applied gains
        for _ in range(3):
            m.key("Z")
        want_z = applied[2] * 10 ** 0.3
        assert m.requested[2] == pytest.approx(want_z)
        np.testing.assert_allclose(m.requested[[0, 1, 3, 4, 5]], applied[[0, 1, 3, 4, 5]])  # nothing untouched moved
        t = wait_for(m, lambda t: t.source == "udp" and abs(t.kp[2] - want_z) < 0.01 * want_z)  # slewed there
        m.key("2")  # preset "approach"
        want = PAPER_MAPPING.gains([0.5, 0.5, -0.6, 0.6, 0.6, 0.6])
        wait_for(m, lambda t: np.allclose(t.kp, want[:3], rtol=0.01) and np.allclose(t.kr, want[3:], rtol=0.01))
        for _ in range(20):
            m.key("X")  # far past the bound
        t = wait_for(m, lambda t: abs(t.kp[0] - 3162.3) < 3.0)
        assert t.flags & GP.TelemetryFlags.CLAMPED and "CLAMPED" in "\n".join(m.lines())
        assert t.req_kp[0] == pytest.approx(m.requested[0])
        m.key(" ")
        wait_for(m, lambda t: t.flags & GP.TelemetryFlags.RECORDING)
        assert m.recording and "recording   ON" in "\n".join(m.lines())
        m.key("s")
        settle(m, 0.3)
        m.key(" ")
        wait_for(m, lambda t: not t.flags & GP.TelemetryFlags.RECORDING)
        assert not m.recording
        m.key("d")
        wait_for(m, lambda t: t.source == "base")
    eps = list(Dataset(rec_dir).episodes())
    assert len(eps) == 1 and eps[0].complete and eps[0].outcome["operator_mark"] is True
    ticks = eps[0].records["tick"]
    assert len(ticks) >= 10 and np.all(np.diff(ticks) == 1)  # one record per tick, none missing
    assert np.all(eps[0].records["source"] == GP.SOURCES.index("udp"))
    # issue 12: a tuner's episode was recorded as gain_source PhaseSchedule (the base source)
    assert eps[0].outcome["gain_source"] == "udp" and eps[0].outcome["gain_sources"] == {"udp": len(ticks)}
    assert eps[0].meta["gain_source"] == "PhaseSchedule"  # the base source, as configured, stays in the header


def test_a_mark_after_the_recording_stopped_lands_on_that_episode(runtime):
    """Issue 12: `s`/`f` with no recording open said "episode marked" and were lost (operator_mark: None)."""
    port, rec_dir = runtime
    with GainClient("127.0.0.1", port) as c:
        m = TeleopModel(c, PAPER_MAPPING, TeleopConfig())
        wait_for(m, lambda t: t.source == "base")
        m.key(" ")
        wait_for(m, lambda t: t.flags & GP.TelemetryFlags.RECORDING)
        settle(m, 0.2)
        m.key(" ")
        wait_for(m, lambda t: not t.flags & GP.TelemetryFlags.RECORDING)
        m.key("f")
        assert "recorded last" in m.message
        end = time.monotonic() + 10
        while time.monotonic() < end:
            eps = list(Dataset(rec_dir).episodes())
            if eps and eps[0].complete and eps[0].outcome.get("operator_mark") is False:
                break
            m.tick()
            time.sleep(0.05)
        assert len(eps) == 1 and eps[0].outcome["operator_mark"] is False, [ep.outcome for ep in eps]


def test_silent_tuner_falls_back_to_safe_gains(runtime):
    port, _ = runtime
    with GainClient("127.0.0.1", port) as c:
        m = TeleopModel(c, PAPER_MAPPING, TeleopConfig(heartbeat_s=0.2))
        m.key("X")
        wait_for(m, lambda t: t.source == "udp")
        m.active = False  # the tuner stops its heartbeat (e.g. it hung)
        t = wait_for(m, lambda t: t.source == "safe")
        assert t.flags & GP.TelemetryFlags.TIMED_OUT and "TIMED OUT" in "\n".join(m.lines())


@pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux not installed")
def test_curses_screen_in_tmux(runtime):
    port, _ = runtime
    session = f"gacteleop{os.getpid()}"
    cmd = f"{sys.executable} -m gac_runtime.cli --log-level error teleop --port {port}"
    subprocess.run(["tmux", "new-session", "-d", "-s", session, "-x", "160", "-y", "30", cmd], check=True, env=ENV)
    try:
        def screen():
            return subprocess.run(["tmux", "capture-pane", "-p", "-t", session], capture_output=True, text=True).stdout

        deadline = time.monotonic() + 15
        while "source base" not in screen() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert "gac teleop" in screen() and "source base" in screen()
        subprocess.run(["tmux", "send-keys", "-t", session, "Z"], check=True)
        deadline = time.monotonic() + 5
        while "source udp" not in screen() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert "source udp" in screen() and "K_p z ->" in screen()
        subprocess.run(["tmux", "send-keys", "-t", session, "q"], check=True)
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True)


def test_an_operator_paced_episode_waits_at_its_start_until_started(tmp_path):
    """Issue 12: schedule-driven episodes ran back to back with no pause for the operator; --paced holds each one."""
    port = free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "gac_runtime", "--log-level", "warning", "run", "--link", "sim", "--paced",
                             "--gain-port", str(port), "--quiet", "--record", str(tmp_path / "rec"), "--summary-json",
                             str(tmp_path / "s.json")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        assert "gain channel udp://" in proc.stdout.readline()
        with GainClient("127.0.0.1", port) as c:
            t0 = c.join(5.0)
            assert t0 is not None
            time.sleep(1.5)  # far longer than the 0.5 s bias phase: still waiting, holding still
            t1 = c.telemetry(1.0)
            assert proc.poll() is None and np.allclose(t1.e_G, t0.e_G, atol=1e-4)  # still there, held still
            assert not (tmp_path / "rec").exists() or not list((tmp_path / "rec").iterdir())
            c.record_start()  # the operator starts it (the tuner's space bar)
            out, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, err
        s = __import__("json").loads((tmp_path / "s.json").read_text())
        assert s["success"], s
        (ep,) = list(Dataset(tmp_path / "rec").episodes())
        assert ep.complete and ep.success
    finally:
        if proc.poll() is None:
            proc.kill()
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "run", "--link", "sim", "--paced", "--no-gain-channel", "--quiet"],
                       capture_output=True, text=True, timeout=60, env=ENV)
    assert r.returncode == 3 and "episode.paced" in r.stderr and "Traceback" not in r.stderr
