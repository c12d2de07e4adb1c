import os
import subprocess
import sys

import numpy as np
import pytest

from gac_runtime.model.kinematics import Kinematics
from gac_runtime.robots import LRMATE200ID7L


def pytest_collection_modifyitems(config, items):
    """Modules holding tests marked ``long(seconds)`` first, the longest such test's module first; within a module
    the order stays (module fixtures are built once). A stable sort: the same order on every xdist worker, and the
    parallel pass of ``make test`` does not end with one worker busy on a long test and the other idle."""
    longest: dict = {}
    for item in items:
        m = item.get_closest_marker("long")
        if m is not None and m.args:
            longest[item.module] = max(longest.get(item.module, 0.0), float(m.args[0]))
    items.sort(key=lambda item: -longest.get(item.module, 0.0))


ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}  # every `gac` subprocess of the tests: its lines as they come


def terminal_sigint() -> None:
    """A child's ``preexec_fn``: SIGINT as in a terminal. A test run started in the background (make test under a CI
    runner, a shell's &) hands its children SIGINT ignored, and Python then never raises KeyboardInterrupt."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def gac_argv(*args: str) -> list[str]:
    """The command line of ``gac ARGS`` in this interpreter."""
    return [sys.executable, "-m", "gac_runtime", *args]


def gac(*args: str, timeout: float = 120, log_level: str | None = None, cwd=None, env=None) -> subprocess.CompletedProcess:
    """Run ``gac ARGS`` to its end (``log_level``: put before the command), its output captured as text; forked from
    the fork server unless ``env`` asks for another environment than the suite's."""
    pre = ("--log-level", log_level) if log_level else ()
    if env is not None:
        return subprocess.run(gac_argv(*pre, *args), capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env)
    p = popen_gac([*pre, *args], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                  cwd=cwd)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        raise
    return subprocess.CompletedProcess(gac_argv(*pre, *args), p.returncode, out, err)


def gac_here(*args: str, cwd=None) -> subprocess.CompletedProcess:
    """``gac ARGS`` through the same entry point (``cli.main``) in this process, its output captured: for a refusal that
    ends before any work, without a fresh interpreter's second of imports. The cwd and the logging set-up are put back
    after; an exception escaping ``main`` (what would be a traceback) fails the test."""
    import contextlib
    import io

    import structlog

    from gac_runtime.cli import main

    out, err = io.StringIO(), io.StringIO()
    saved, here = structlog.get_config(), os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(list(args))
            except SystemExit as e:  # argparse's own refusals
                rc = e.code if isinstance(e.code, int) else int(e.code is not None)
    finally:
        os.chdir(here)
        structlog.configure(**saved)
    return subprocess.CompletedProcess(["gac", *args], rc, out.getvalue(), err.getvalue())


def start_emulator(*args: str, log_level: str = "error", stderr=subprocess.DEVNULL, env=None) -> subprocess.Popen:
    """``gac --log-level L emulator ARGS`` started and bound: its first stdout line ("gac emulator: ...") is read
    before this returns, so its port is open."""
    argv = ("--log-level", log_level, "emulator", *args)
    p = subprocess.Popen(gac_argv(*argv), stdout=subprocess.PIPE, stderr=stderr, text=True, env=env) \
        if env is not None else popen_gac(list(argv), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=stderr,
                                          text=True)
    line = p.stdout.readline()
    if "gac emulator:" not in line:
        p.kill()
        _, err = p.communicate()
        pytest.fail(f"gac emulator {' '.join(args)} did not start: {line!r} {err or ''}")
    return p


def stop(p: subprocess.Popen, timeout: float = 10.0) -> None:
    """SIGTERM (a clean end: its summary is written), SIGKILL after ``timeout``."""
    if p.poll() is None:
        p.terminate()
    try:
        p.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()


@pytest.fixture
def emulator():
    """``emulator(*args, **kw)`` starts a bound ``gac emulator`` (``start_emulator``); any still running at the end of
    the test is stopped, whatever the test's outcome."""
    started: list[subprocess.Popen] = []

    def start(*args: str, **kw) -> subprocess.Popen:
        started.append(start_emulator(*args, **kw))
        return started[-1]

    yield start
    for p in started:
        stop(p)


@pytest.fixture
def arm_emulator(emulator):
    """``arm_emulator(robot, protocol, port, *args, log_level="warning")``: ``gac emulator --robot R --protocol P`` on a
    loopback address of its own whose TCP ``port`` is free (a vendor's client always connects to one port: FCI's 1337,
    RTDE's 30004); returns (host, process), stopped at the test's end."""
    from gac_runtime.apps.procs import free_loopback_host

    def start(robot: str, protocol: str, port: int, *args: str, log_level: str = "warning"):
        host = free_loopback_host(port)
        return host, emulator("--robot", robot, "--protocol", protocol, "--host", host, *args, log_level=log_level,
                              stderr=subprocess.PIPE)

    return start


@pytest.fixture(scope="session")
def robot():
    return LRMATE200ID7L


@pytest.fixture(scope="session")
def kin(robot):
    return Kinematics(robot)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def recorded_sim(tmp_path_factory):
    """A folder holding one episode of `default` recorded by `gac run --link sim` (the whole runtime, format 2)."""
    import subprocess
    import sys

    d = tmp_path_factory.mktemp("rec_sim")
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "error", "run", "--link", "sim", "--quiet",
                        "--no-gain-channel", "--record", str(d), "--record-auto"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return d


def start_hover_runtime(tmp_path, *extra: str):
    """`gac run` on a task that cannot end early (the goal hovers above the hole, 60 s limit, no stuck test), with a
    gain channel on a free port and recording into tmp_path/rec: (process, gain port, recording folder)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    import yaml

    from gac_runtime.apps.procs import free_udp_port

    d = yaml.safe_load((Path(__file__).resolve().parents[1] / "configs" / "tasks" / "default.yaml").read_text())
    d.update(name="hover", time_limit_s=60.0)
    d["goal"]["position"] = [0.0, 0.0, 0.05]
    d["stuck"]["duration_s"] = 100.0
    task = tmp_path / "hover.yaml"
    task.write_text(yaml.safe_dump(d))
    port = free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "gac_runtime", "--log-level", "warning", "run", "--link", "sim",
                             "--pacing", "fixed_rate", "--task", str(task), "--gain-port", str(port), "--quiet",
                             "--record", str(tmp_path / "rec"), *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert "gain channel udp://" in proc.stdout.readline()
    return proc, port, tmp_path / "rec"


def _children(pid: int) -> list[int]:
    """Direct child processes of pid (Linux /proc)."""
    import os

    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
                if int(fields[1]) == pid and fields[0] != "Z":
                    out.append(int(entry))
            except (OSError, IndexError, ValueError):
                continue
    return out


MODULE_PROCESSES: set[int] = set()  # pids a module-scoped fixture keeps across its tests (it stops them itself)


@pytest.fixture(autouse=True)
def no_leftover_processes():
    """A failing test must not leave an emulator or runtime running (it would load every later measurement)."""
    import os
    import signal

    yield
    for p in list(_FORKED):  # the fork server's children of this test
        if p.pid not in MODULE_PROCESSES and p.poll() is None:
            p.kill()
            p.wait(10)
    for pid in _children(os.getpid()):
        if pid in MODULE_PROCESSES:
            continue
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                cmd = f.read()
        except OSError:
            continue
        if b"gac_runtime" in cmd:
            os.kill(pid, signal.SIGKILL)


# ------------------------------------------------------------------ the fork server (tests/zygote.py)
class ForkedProcess:
    """A `gac` process forked by the suite's fork server: as a ``subprocess.Popen`` for what the tests use of one (pid,
    stdin / stdout / stderr pipes, poll, wait, communicate, send_signal, terminate, kill, returncode)."""

    def __init__(self, args, conn, pid, stdin, stdout, stderr):
        self.args, self._conn, self.pid = args, conn, pid
        self.stdin, self.stdout, self.stderr = stdin, stdout, stderr
        self.returncode = None
        self._rx = b""

    def _read_exit(self, timeout: float | None) -> bool:
        import json
        import select

        if self.returncode is not None:
            return True
        while b"\n" not in self._rx:
            r, _, _ = select.select([self._conn], [], [], timeout)
            if not r:
                return False
            data = self._conn.recv(4096)
            if not data:  # the server went away: the child cannot be waited for
                self.returncode = -9
                return True
            self._rx += data
        self.returncode = json.loads(self._rx.split(b"\n")[0])["returncode"]
        self._conn.close()
        _FORKED.discard(self)
        return True

    def poll(self):
        self._read_exit(0)
        return self.returncode

    def wait(self, timeout: float | None = None):
        if not self._read_exit(timeout):
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self.returncode

    def send_signal(self, sig) -> None:
        if self.poll() is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def terminate(self) -> None:
        import signal

        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        import signal

        self.send_signal(signal.SIGKILL)

    def communicate(self, input=None, timeout: float | None = None):
        import selectors
        import time

        if self.stdin is not None:
            if input:
                self.stdin.write(input)
            self.stdin.close()
        end = None if timeout is None else time.monotonic() + timeout
        chunks = {f: [] for f in (self.stdout, self.stderr) if f is not None}
        sel = selectors.DefaultSelector()
        for f in chunks:
            sel.register(f.fileno(), selectors.EVENT_READ, f)
        while sel.get_map():
            left = None if end is None else end - time.monotonic()
            if left is not None and left <= 0:
                raise subprocess.TimeoutExpired(self.args, timeout)
            for key, _ in sel.select(left):
                data = os.read(key.fd, 65536)
                if data:
                    chunks[key.data].append(data)
                else:
                    sel.unregister(key.fd)
        out = []
        for f in (self.stdout, self.stderr):
            if f is None:
                out.append(None)
                continue
            raw = b"".join(chunks[f])
            out.append(raw.decode("utf-8", "replace") if getattr(f, "encoding", None) else raw)
            f.close()
        self.wait(None if end is None else max(0.0, end - time.monotonic()))
        return tuple(out)


_FORKED: set = set()  # forked processes not yet seen to end (swept after each test, as the suite's own children)
_ZYGOTE: dict = {}


def _fork_server():
    """The fork server of this test process, started on first use (None where the suite runs without it:
    GAC_TEST_FORK=0)."""
    import tempfile

    if os.environ.get("GAC_TEST_FORK", "1") == "0":
        return None
    if "path" not in _ZYGOTE:
        path = os.path.join(tempfile.mkdtemp(prefix="gac_zygote_"), "s")
        p = subprocess.Popen([sys.executable, os.path.join(os.path.dirname(__file__), "zygote.py"), path],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=ENV)
        if p.stdout.readline().strip() != "ready":
            p.kill()
            raise RuntimeError("the fork server did not start")
        _ZYGOTE.update(path=path, proc=p)
        MODULE_PROCESSES.add(p.pid)
    return _ZYGOTE["path"]


def _std(spec, mode: str, own: int):
    """(the child's fd, the parent's end or None, a fd to close after the fork or None) for a Popen-style spec."""
    if spec is None:
        return own, None, None
    if spec == subprocess.DEVNULL:
        fd = os.open(os.devnull, os.O_RDWR)
        return fd, None, fd
    if spec == subprocess.PIPE:
        r, w = os.pipe()
        return (r, w, r) if mode == "w" else (w, r, w)
    fd = spec if isinstance(spec, int) else spec.fileno()
    return fd, None, None


def popen_gac(argv: list[str], stdin=None, stdout=None, stderr=None, text: bool = False, cwd=None):
    """``subprocess.Popen(gac_argv(*argv), ...)``, forked from the fork server (a ``ForkedProcess``), or a real Popen
    when the suite runs without it."""
    import array
    import json
    import socket

    path = _fork_server()
    if path is None:
        return subprocess.Popen(gac_argv(*argv), stdin=stdin, stdout=stdout, stderr=stderr, text=text, cwd=cwd, env=ENV)
    ends = [_std(stdin, "w", 0), _std(stdout, "r", 1), _std(stderr, "r", 2)]
    conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    conn.connect(path)
    msg = json.dumps({"argv": list(argv), "cwd": os.path.abspath(cwd or os.getcwd()), "env": ENV}).encode() + b"\n"
    conn.sendmsg([msg], [(socket.SOL_SOCKET, socket.SCM_RIGHTS, array.array("i", [e[0] for e in ends]))])
    for _, _, close in ends:
        if close is not None:
            os.close(close)
    rx = b""
    while b"\n" not in rx:
        data = conn.recv(4096)
        if not data:
            raise RuntimeError("the fork server closed the connection")
        rx += data
    line, _, rest = rx.partition(b"\n")
    pid = json.loads(line)["pid"]
    files = []
    for (_, parent, _), mode in zip(ends, ("w", "r", "r")):
        files.append(None if parent is None else os.fdopen(parent, mode + ("" if text else "b"),
                                                             **({"encoding": "utf-8", "errors": "replace"} if text else {})))
    p = ForkedProcess(gac_argv(*argv), conn, pid, *files)
    p._rx = rest
    _FORKED.add(p)
    return p
