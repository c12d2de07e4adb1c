"""Fixed-rate timing in the ur_rtde manner: sleep until shortly before the deadline, then spin.

Deadlines are absolute (t0 + k * period), so lateness does not accumulate into drift; a tick that overran
a whole period skips the deadlines it missed instead of bursting to catch up.
"""

from __future__ import annotations

import threading
import time
from array import array
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

_perf_ns = time.perf_counter_ns


class Rate:
    """``rate.start()``; then each tick ``late_ns = rate.wait()`` returns at the next deadline."""

    def __init__(self, period_s: float, spin_s: float = 0.0003):
        if not period_s > 0:
            raise ValueError(f"period_s: must be > 0, got {period_s}")
        self.period_ns = int(round(period_s * 1e9))
        self.spin_ns = int(round(spin_s * 1e9))
        self._next = 0
        self.overruns = 0  # ticks whose work ended after their deadline
        self.skipped = 0  # deadlines skipped after overruns

    @property
    def next_deadline_ns(self) -> int:
        return self._next

    def start(self) -> int:
        now = time.perf_counter_ns()
        self._next = now + self.period_ns
        return now

    def wait(self) -> int:
        """Sleep+spin until the next deadline; returns wake-up lateness in ns (negative never)."""
        now = time.perf_counter_ns()
        if now >= self._next:  # overran: the work of this tick ended after its deadline
            self.overruns += 1
            behind = (now - self._next) // self.period_ns
            if behind:
                self.skipped += behind
                self._next += behind * self.period_ns
            deadline = self._next
            self._next += self.period_ns
            return now - deadline
        sleep_ns = self._next - now - self.spin_ns
        if sleep_ns > 0:
            time.sleep(sleep_ns * 1e-9)
        deadline = self._next
        while True:
            now = time.perf_counter_ns()
            if now >= deadline:
                break
        self._next = deadline + self.period_ns
        return now - deadline


class TickStats:
    """Per-tick samples in preallocated arrays (a ring when the run is longer than ``capacity``)."""

    def __init__(self, capacity: int):
        self.capacity = max(1, int(capacity))
        self.compute_ns = np.zeros(self.capacity, dtype=np.int64)
        self.late_ns = np.zeros(self.capacity, dtype=np.int64)
        self.cpu_ns = np.zeros(self.capacity, dtype=np.int64)
        self.reply_ns = np.zeros(self.capacity, dtype=np.int64)
        self.n = 0
        self.n_reply = 0

    def add(self, compute_ns: int, late_ns: int, cpu_ns: int = 0) -> None:
        """One tick: its wall time, the wake-up lateness before it, and its thread CPU time (thread_time_ns)."""
        i = self.n % self.capacity
        self.compute_ns[i] = compute_ns
        self.late_ns[i] = late_ns
        self.cpu_ns[i] = cpu_ns
        self.n += 1

    def add_reply(self, reply_ns: int) -> None:
        """One tick's status arrival (at this host's socket) to its command sent, where the link can tell."""
        self.reply_ns[self.n_reply % self.capacity] = reply_ns
        self.n_reply += 1

    @staticmethod
    def _pct(a: np.ndarray) -> dict[str, float]:
        if a.size == 0:
            return {"p50": 0.0, "p99": 0.0, "max": 0.0}
        us = a / 1e3
        return {"p50": float(np.percentile(us, 50)), "p99": float(np.percentile(us, 99)), "max": float(us.max())}

    def summary(self) -> dict[str, dict[str, float]]:
        k = min(self.n, self.capacity)
        out = {"tick_compute_us": self._pct(self.compute_ns[:k]), "wake_late_us": self._pct(self.late_ns[:k]),
               "tick_cpu_us": self._pct(self.cpu_ns[:k]), "reply_us": {}}
        if self.n_reply:
            out["reply_us"] = self._pct(self.reply_ns[:min(self.n_reply, self.capacity)])
        return out


class SectionTimer:
    """Named, timed sections of a hot loop (LeRobot's cycle timer): ``start()``, then ``lap(i)`` after section i.

    Samples go into preallocated rings (``array.array``: a lap is Python int arithmetic and one store, no numpy
    scalars); ``summary()`` gives p50/p99/max per section in µs.
    """

    def __init__(self, names: tuple[str, ...], capacity: int):
        self.names = names
        self.index = {n: i for i, n in enumerate(names)}
        self.capacity = max(1, int(capacity))
        self._rings = [array("q", bytes(8 * self.capacity)) for _ in names]
        self._counts = [0] * len(names)
        self._t = 0

    def start(self, now_ns: int | None = None) -> None:
        self._t = time.perf_counter_ns() if now_ns is None else now_ns

    def lap(self, i: int) -> None:
        """Section ``i`` (its index in ``names``) ended now (not counted before the first ``start``: a lap outside the
        loop, e.g. the kinematics at connect, would be timed from nothing)."""
        now = _perf_ns()
        t = self._t
        self._t = now
        if t == 0:
            return
        n = self._counts[i]
        self._rings[i][n % self.capacity] = now - t
        self._counts[i] = n + 1

    def samples(self, i: int) -> np.ndarray:
        """Section i's samples so far (the newest ``capacity`` of them), ns."""
        return np.frombuffer(self._rings[i], dtype=np.int64)[: min(self._counts[i], self.capacity)].copy()

    def summary(self) -> dict[str, dict[str, float]]:
        return {name: TickStats._pct(self.samples(i)) for i, name in enumerate(self.names)}


# what a process says while numba compiles the kernels instead of loading them from its cache (control/step.py,
# emulator/controller.py, apps/demo.py)
KERNELS_COMPILING = ("numba is compiling the control kernels: the first run after an install or an upgrade takes 20-30 s "
                     "more; later runs load them from its cache")


@contextmanager
def notice_if_slow(after_s: float, notice: Callable[[], None]) -> Iterator[None]:
    """Call ``notice()`` (from a timer thread, once) if the block is still running ``after_s`` seconds in: a start-up
    step that is quick when cached and slow when not (numba compiling the kernels after an install) says so while it
    runs. The timer is gone when the block ends."""
    timer = threading.Timer(after_s, notice)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
        timer.join()
