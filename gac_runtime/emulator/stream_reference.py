"""The emulated J519 servo reference: the commanded position samples, as the servo is asked to follow them.

Commands arrive as position samples at irregular cycles (a late one is dropped, a lost one never comes). The
reference runs ``delay`` cycles behind the newest cycle and interpolates linearly between the samples it has; past
the newest sample it coasts at the last samples' velocity (a real J519 holds the last velocity through silence,
~120 ms). A sample that comes while it coasts is re-joined from where the reference stands, never by a jump. Two
moving averages (the servo's acc/dec filters) then smooth the velocity steps at the samples: the acceleration the
servo is asked for is at most a step over the first filter's length, the jerk at most over both lengths' product.
"""

from __future__ import annotations

import collections

import numpy as np


class MovingAverage:
    """A moving average over the last ``n`` samples of a vector, starting full of ``x0`` (at rest)."""

    def __init__(self, x0: np.ndarray, n: int):
        self.buf = np.tile(np.asarray(x0, dtype=float), (max(1, int(n)), 1))
        self.i = 0

    def push(self, x: np.ndarray) -> np.ndarray:
        self.buf[self.i] = x
        self.i = (self.i + 1) % len(self.buf)
        return self.buf.mean(axis=0)  # not a running sum: no drift over a long stream


class StreamReference:
    """The servo's position reference from position samples: interpolated ``delay`` cycles late, coasting past the
    newest, filtered. ``add`` a sample in the cycle it is taken; ``step`` once per cycle gives that cycle's target."""

    def __init__(self, q0: np.ndarray, cycle: int, delay: int, filter_cycles: tuple[int, ...]):
        self.delay = max(0, int(delay))
        self.samples: collections.deque = collections.deque([(cycle - 1, np.asarray(q0, dtype=float).copy())])
        self.started = False  # a sample has come: before it the arm is at rest at q0
        self.r = self.samples[0][1].copy()  # the unfiltered reference of the last step
        self._tau = None  # the reference time of the last step (cycles)
        self.filters = [MovingAverage(self.r, n) for n in filter_cycles]
        self._real = collections.deque(maxlen=2)  # the last two samples taken (not re-join points): the coast's velocity
        self.ended = False  # the last sample came: the reference ends there, no coast past it

    def add(self, cycle: int, q: np.ndarray) -> None:
        """A commanded position taken in ``cycle``."""
        q = np.asarray(q, dtype=float).copy()
        if not self.started:  # at rest at q0 until the cycle before the first sample
            self.started = True
            self.samples[-1] = (cycle - 1, self.samples[-1][1])
        elif self._tau is not None and self._tau > self.samples[-1][0]:
            self.samples.append((self._tau, self.r.copy()))  # coasting: re-join from where the reference stands
        self.samples.append((cycle, q))
        self._real.append((cycle, q))

    def end(self) -> None:
        """The stream's last sample has come: the reference goes to it and stands."""
        self.ended = True

    def velocity(self) -> np.ndarray:
        """The two newest samples' velocity (rad/cycle): what a coast holds."""
        if len(self._real) < 2 or self.ended:
            return np.zeros_like(self.r)
        (c0, q0), (c1, q1) = self._real
        return (q1 - q0) / (c1 - c0)

    def step(self, cycle: int) -> np.ndarray:
        """This cycle's target: the reference at ``cycle - delay``, through the filters."""
        tau = cycle - self.delay
        s = self.samples
        while len(s) > 2 and s[1][0] <= tau:
            s.popleft()  # a sample no later reference time needs (two kept: the coast's velocity)
        if len(s) == 1 or tau <= s[0][0]:
            r = s[0][1]  # at rest before the first sample
        elif tau >= s[-1][0]:
            r = s[-1][1] + self.velocity() * (tau - s[-1][0])  # past the newest: coast at the last velocity
        else:
            (c0, q0), (c1, q1) = s[0], s[1]
            r = q0 + (q1 - q0) * ((tau - c0) / (c1 - c0))
        self.r, self._tau = r, tau
        for f in self.filters:
            r = f.push(r)
        return r

    def settled(self, cycle: int) -> bool:
        """The reference has passed the newest sample and its filters have emptied: it stands still."""
        return cycle - self.delay >= self.samples[-1][0] + sum(len(f.buf) for f in self.filters)
