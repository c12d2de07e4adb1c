"""A fault-injecting UDP proxy between a robot link's client and its robot, for tests and the soak benchmark.

    client  ──►  proxy.address  ──►  robot      (and back)

Each datagram, in either direction, may be dropped (``loss``), delayed by up to ``jitter_s``, duplicated,
held back behind the next one (``reorder``), have one random bit flipped (``bitflip``), or fall into a
``blackout`` (everything dropped for a while). One client at a time: the first sender is the client; the robot's
replies go back to it. Seeded: the same faults for the same traffic.
"""

from __future__ import annotations

import heapq
import select
import socket
import threading
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Faults:
    loss: float = 0.0  # probability a datagram is dropped
    jitter_s: float = 0.0  # each datagram delayed uniformly in [0, jitter_s]
    duplicate: float = 0.0  # probability a datagram is sent twice
    reorder: float = 0.0  # probability a datagram is held back until the next one in its direction has gone
    bitflip: float = 0.0  # probability one random bit of a datagram is flipped
    blackout: tuple[float, float] | None = None  # (start, duration) s after the first datagram: all dropped
    seed: int = 0


class FaultProxy(threading.Thread):
    def __init__(self, target: tuple[str, int], faults: Faults = Faults(), host: str = "127.0.0.1"):
        super().__init__(name="gac-faultproxy", daemon=True)
        self.target = target
        self.faults = faults
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the client talks to this one
        self.front.bind((host, 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # this one talks to the robot
        self.back.bind((host, 0))
        self.address = self.front.getsockname()
        self.client: tuple | None = None
        self.rng = np.random.default_rng(faults.seed)
        self.counts = Counter()
        self._queue: list = []  # (due, n, socket, data, addr)
        self._held: dict[str, tuple] = {}
        self._n = 0
        self._t0: float | None = None
        self._halt = threading.Event()

    def retarget(self, target: tuple[str, int]) -> None:
        """Point at a restarted robot (same client)."""
        self.target = target

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=2)
        self.front.close()
        self.back.close()

    def _fate(self, direction: str, data: bytes, sock: socket.socket, addr) -> None:
        f, now = self.faults, time.monotonic()
        self._t0 = now if self._t0 is None else self._t0
        self.counts[f"{direction}_in"] += 1
        if f.blackout is not None and f.blackout[0] <= now - self._t0 < f.blackout[0] + f.blackout[1]:
            self.counts[f"{direction}_blackout"] += 1
            return
        if self.rng.random() < f.loss:
            self.counts[f"{direction}_lost"] += 1
            return
        if self.rng.random() < f.bitflip:
            b = bytearray(data)
            i = int(self.rng.integers(0, len(b) * 8))
            b[i // 8] ^= 1 << (i % 8)
            data = bytes(b)
            self.counts[f"{direction}_flipped"] += 1
        copies = 2 if self.rng.random() < f.duplicate else 1
        self.counts[f"{direction}_duplicated"] += copies - 1
        for _ in range(copies):
            due = now + (self.rng.uniform(0, f.jitter_s) if f.jitter_s > 0 else 0.0)
            if self.rng.random() < f.reorder and direction not in self._held:
                self._held[direction] = (sock, data, addr)  # goes out right after the next one
                self.counts[f"{direction}_reordered"] += 1
                continue
            self._push(due, sock, data, addr)
            held = self._held.pop(direction, None)
            if held is not None:
                self._push(due + 1e-6, *held)

    def _push(self, due, sock, data, addr) -> None:
        self._n += 1
        heapq.heappush(self._queue, (due, self._n, sock, data, addr))

    def run(self) -> None:
        while not self._halt.is_set():
            timeout = 0.01
            if self._queue:
                timeout = max(0.0, min(timeout, self._queue[0][0] - time.monotonic()))
            try:
                r, _, _ = select.select([self.front, self.back], [], [], timeout)
            except (OSError, ValueError):
                return
            for s in r:
                try:
                    data, addr = s.recvfrom(4096)
                except OSError:
                    continue
                if s is self.front:
                    self.client = addr
                    self._fate("up", data, self.back, self.target)
                elif self.client is not None:
                    self._fate("down", data, self.front, self.client)
            now = time.monotonic()
            while self._queue and self._queue[0][0] <= now:
                _, _, sock, data, addr = heapq.heappop(self._queue)
                try:
                    sock.sendto(data, addr if sock is self.front else self.target)
                except OSError:
                    self.counts["send_error"] += 1
