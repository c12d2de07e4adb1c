"""What a peer process on the other CPU costs a hot tick: the same fixed work timed right after a status arrives. Prints JSON.

The work is a tick's kinematics and solve (pinocchio: joint Jacobians, tool placement, the body Jacobian, a 6x6
solve), kept hot by running it again and again while the status is awaited (``loop.rehearse_repeat``). A peer
process sends a 200-byte datagram every 8 ms and waits for the reply: not at all (``none``), sleeping in
``select()`` (``sleep``: the emulator's default), or polling (``poll``: ``gac emulator --spin``). Timed: the work
right after the status, the reply's ``sendto``, the work right after it; beside the same work and ``sendto`` in a
tight loop.
On a machine where the tick's code alone decides, every row is the tight loop's; the difference is what the
machine (here: the hypervisor) takes from a loop that talks to another process.
Run: .venv/bin/python benchmarks/peer_interference.py [--seconds 5]
"""

import argparse
import json
import os
import platform
import select
import socket
import subprocess
import sys
import time

import numpy as np

PERIOD_NS = 8_000_000


def peer(port: int, wait: str, seconds: float) -> None:
    """Every 8 ms: a status to ``port``, then the reply awaited as ``wait`` says (none, sleep, poll)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    data, buf = bytes(200), bytearray(2048)
    t = time.perf_counter_ns()
    end = t + int(seconds * 1e9)
    while t < end:
        t += PERIOD_NS
        while time.perf_counter_ns() < t:
            time.sleep(max(0.0, (t - time.perf_counter_ns()) * 1e-9))
        s.sendto(data, ("127.0.0.1", port))
        reply_by = time.perf_counter_ns() + PERIOD_NS // 2
        while wait != "none" and time.perf_counter_ns() < reply_by:
            if wait == "sleep":
                select.select([s], [], [], (reply_by - time.perf_counter_ns()) * 1e-9)
            try:
                s.recv_into(buf)
                break
            except BlockingIOError:
                pass


def measure(wait: str, seconds: float) -> dict:
    import pinocchio as pin

    from gac_runtime.model.kinematics import Kinematics
    from gac_runtime.robots import LRMATE200ID7L

    kin = Kinematics(LRMATE200ID7L)
    q = np.array(LRMATE200ID7L.q_home, dtype=float)
    rhs = np.ones(6)

    def work() -> None:
        pin.computeJointJacobians(kin.model, kin.data, q)
        pin.updateFramePlacement(kin.model, kin.data, kin.tool_id)
        np.linalg.solve(kin.jacobian_body(), rhs)

    for _ in range(2000):
        work()
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    if wait == "tight":  # the work, and a sendto to a socket of this process (drained after each), back to back
        a, b = np.empty(20000, dtype=np.int64), np.empty(20000, dtype=np.int64)
        tx, to, buf = socket.socket(socket.AF_INET, socket.SOCK_DGRAM), rx.getsockname(), bytearray(2048)
        for i in range(len(a)):
            t0 = time.perf_counter_ns()
            work()
            t1 = time.perf_counter_ns()
            tx.sendto(bytes(100), to)
            b[i] = time.perf_counter_ns() - t1
            a[i] = t1 - t0
            rx.recv_into(buf)
        return {"work_us": _pct(a), "sendto_us": _pct(b)}
    proc = subprocess.Popen([sys.executable, __file__, "--peer", wait, "--port", str(rx.getsockname()[1]),
                             "--seconds", str(seconds)])
    after, send, after_send = [], [], []
    buf, reply = bytearray(2048), bytes(100)
    try:
        while proc.poll() is None:
            addr = None
            t_give_up = time.perf_counter_ns() + 2 * PERIOD_NS
            while addr is None and time.perf_counter_ns() < t_give_up:
                work()  # the rehearsal: hot when the status comes
                try:
                    _, addr = rx.recvfrom_into(buf)
                except BlockingIOError:
                    pass
            if addr is None:
                continue
            t0 = time.perf_counter_ns()
            work()
            t1 = time.perf_counter_ns()
            rx.sendto(reply, addr)
            t2 = time.perf_counter_ns()
            work()
            t3 = time.perf_counter_ns()
            after.append(t1 - t0), send.append(t2 - t1), after_send.append(t3 - t2)
    finally:
        proc.wait(timeout=seconds + 10)
    return {"statuses": len(after), "work_after_status_us": _pct(after), "sendto_us": _pct(send),
            "work_after_reply_us": _pct(after_send)}


def _pct(ns) -> dict:
    a = np.asarray(ns, dtype=float)[5:] / 1e3
    return {"p50": round(float(np.percentile(a, 50)), 2), "p99": round(float(np.percentile(a, 99)), 2)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--peer", choices=["none", "sleep", "poll"])
    ap.add_argument("--port", type=int)
    args = ap.parse_args()
    if args.peer:
        peer(args.port, args.peer, args.seconds)
        return
    out = {"benchmark": "peer_interference", "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                                                        "load_1min": os.getloadavg()[0]},
           "tight": measure("tight", args.seconds)}
    for wait in ("none", "sleep", "poll"):
        out[f"peer_{wait}"] = measure(wait, args.seconds)
    t = out["tight"]["work_us"]["p50"]
    out["slowdown_after_status_p50"] = {w: round(out[f"peer_{w}"]["work_after_status_us"]["p50"] / t, 2)
                                        for w in ("none", "sleep", "poll")}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
