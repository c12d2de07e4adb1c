"""Real-time options (loop.realtime, gac run --rt): applied where the OS permits, one clear line where it refuses."""

import json
import os
import subprocess
import sys
import resource
import shutil

import pytest

from gac_runtime.common.errors import PreflightError
from gac_runtime.common.realtime import RealtimeConfig, apply_realtime, reset_realtime

pytestmark = pytest.mark.serial  # loop timing against the wall clock: run alone, after the parallel pass (make test)

def unprivileged(*args):
    """A `gac` child that cannot have real-time: root drops CAP_SYS_NICE and CAP_IPC_LOCK (setpriv); limits 0."""
    cmd = [sys.executable, "-m", "gac_runtime", *args]
    if os.geteuid() == 0:
        if shutil.which("setpriv") is None:
            pytest.skip("root without setpriv: cannot make a child the OS refuses")
        cmd = ["setpriv", "--bounding-set", "-sys_nice,-ipc_lock", *cmd]

    def limits():
        resource.setrlimit(resource.RLIMIT_MEMLOCK, (65536, 65536))
        resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, preexec_fn=limits,
                          env={**os.environ, "PYTHONUNBUFFERED": "1"})


def test_what_the_os_permits_is_applied_and_reported():
    cpu = sorted(os.sched_getaffinity(0))[-1]
    before = os.sched_getaffinity(0)
    try:
        r = apply_realtime(RealtimeConfig(cpus=(cpu,)))
        assert r["applied"]["cpus"] == [cpu] and os.sched_getaffinity(0) == {cpu} and not r["refused"]
    finally:
        os.sched_setaffinity(0, before)
        reset_realtime()


def test_a_refusal_is_one_line_and_the_run_goes_on_or_stops_before_motion_when_required(tmp_path):
    args = ["--log-level", "warning", "run", "--link", "sim", "--quiet", "--no-gain-channel", "--rt"]
    r = unprivileged(*args, "--summary-json", str(tmp_path / "a.json"))
    assert "Traceback" not in r.stderr, r.stderr
    s = json.loads((tmp_path / "a.json").read_text())
    if "priority" in s["realtime"]["applied"]:
        pytest.skip("this user may use SCHED_FIFO: nothing is refused here")
    assert s["success"] and r.returncode == 0, r.stderr
    refused = s["realtime"]["refused"]
    assert "SCHED_FIFO priority 80 refused" in refused["priority"] and "rtprio" in refused["priority"]
    assert "locking memory refused" in refused["lock_memory"] and "memlock" in refused["lock_memory"]
    lines = [ln for ln in r.stderr.splitlines() if "realtime_refused" in ln]
    assert len(lines) == 2, r.stderr  # one line per refusal
    r = unprivileged(*args, "--set", "loop.realtime.require=true")
    assert r.returncode == 3 and "Traceback" not in r.stderr, r.stderr  # a pre-flight refusal, before any motion
    assert "SCHED_FIFO priority 80 refused" in r.stderr.strip().splitlines()[-1]


def test_require_raises_a_preflight_error_in_process():
    if os.geteuid() == 0:
        pytest.skip("root may do everything asked here")
    with pytest.raises(PreflightError, match="refused"):
        apply_realtime(RealtimeConfig(priority=80, require=True))
