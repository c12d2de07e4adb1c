"""A fork server for the suite's `gac` processes: `python tests/zygote.py SOCKET`.

Every `gac` process a test starts pays ~0.75 s of CPU before its first line: numpy, numba (and its kernels' cache),
MuJoCo and pinocchio imported anew. This process imports them once and forks a child per request: the child is
`python -m gac_runtime ARGS` from the entry point on (the same ``cli.main``, its own pid, cwd, environment, stdin,
stdout and stderr, signals to its pid as to any process). Nothing the command does runs before the fork: the parent
only imports, so no thread, socket or RNG state of a run is shared.

Protocol, one Unix-socket connection per child: the client sends a JSON line {argv, cwd, env} with its three file
descriptors (SCM_RIGHTS); the server answers {"pid": N}, then {"returncode": RC} when the child ends (-N: killed by
signal N, as subprocess reports it).
"""

import array
import json
import os
import select
import signal
import socket
import sys


def preload() -> None:
    import importlib

    for name in ("numpy", "mujoco", "pinocchio"):
        importlib.import_module(name)

    from gac_runtime.cli import COMMANDS
    from gac_runtime.core import kernels

    for name in COMMANDS:
        importlib.import_module(f"gac_runtime.cli.{name}")

    for name in ("gac_runtime.emulator.server", "gac_runtime.emulator.controller", "gac_runtime.runtime",
                 "gac_runtime.robots.gac.robot", "gac_runtime.robots.sim.robot", "gac_runtime.control.step"):
        __import__(name)
    kernels.compile_all()  # the kernels' cache loaded once: a child calls them at once


def child(conn: socket.socket, req: dict, fds: list[int], listener: socket.socket) -> None:
    """In the forked child: become `python -m gac_runtime ARGS` and never return."""
    code = 1
    try:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGCHLD, signal.SIGPIPE, signal.SIGUSR1, signal.SIGUSR2):
            signal.signal(sig, signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL)
        signal.signal(signal.SIGPIPE, signal.SIG_IGN)  # as Python sets it at start
        for target, fd in enumerate(fds):
            os.dup2(fd, target)
        keep = {0, 1, 2}
        for fd in fds + [conn.fileno(), listener.fileno()]:
            if fd not in keep:
                os.close(fd)
        os.chdir(req["cwd"])
        os.environ.clear()
        os.environ.update(req["env"])
        sys.argv = [os.path.join(os.path.dirname(sys.modules["gac_runtime"].__file__), "__main__.py"), *req["argv"]]
        from gac_runtime.cli import main

        try:
            code = main(req["argv"])
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        except KeyboardInterrupt:
            code = 130
        except BaseException:  # noqa: BLE001 - what an uncaught exception does to a Python process
            import traceback

            traceback.print_exc()
            code = 1
    finally:
        try:  # what an interpreter's exit does: wait for its threads, run its atexit functions, flush
            import atexit
            import threading

            threading._shutdown()
            atexit._run_exitfuncs()
            sys.stdout.flush()
            sys.stderr.flush()
        except BaseException:  # noqa: BLE001
            pass
        os._exit(code if isinstance(code, int) else 1)


def serve(path: str) -> None:
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(path)
    listener.listen(64)
    print("ready", flush=True)
    children: dict[int, socket.socket] = {}
    while True:
        r, _, _ = select.select([listener, sys.stdin], [], [], 0.005)
        if sys.stdin in r and not sys.stdin.buffer.read1(1):  # the test worker is gone: so is this server
            break
        if listener in r:
            conn, _ = listener.accept()
            fds = array.array("i")
            msg, anc, _, _ = conn.recvmsg(65536, socket.CMSG_LEN(3 * fds.itemsize))
            for level, kind, data in anc:
                if level == socket.SOL_SOCKET and kind == socket.SCM_RIGHTS:
                    fds.frombytes(data[:len(data) - len(data) % fds.itemsize])
            while not msg.endswith(b"\n"):
                msg += conn.recv(65536)
            req = json.loads(msg)
            sys.stdout.flush()
            sys.stderr.flush()
            pid = os.fork()
            if pid == 0:
                child(conn, req, list(fds), listener)
            for fd in fds:
                os.close(fd)
            conn.sendall(json.dumps({"pid": pid}).encode() + b"\n")
            children[pid] = conn
        while children:
            try:
                pid, status = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                break
            if pid == 0:
                break
            conn = children.pop(pid, None)
            if conn is not None:
                rc = -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)
                try:
                    conn.sendall(json.dumps({"returncode": rc}).encode() + b"\n")
                except OSError:
                    pass
                conn.close()
    for pid in children:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


if __name__ == "__main__":
    preload()
    serve(sys.argv[1])
