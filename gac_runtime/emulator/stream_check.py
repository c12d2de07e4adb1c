"""What a controller checks of the command stream it receives: velocity, acceleration and jerk of every axis.

``StreamCheck.feed`` takes each valid command's joint velocity with the number of controller cycles since the
previous one, and says what it broke (None: nothing). The gac-protocol controller counts violations; the Stream
Motion controller stops with an alarm on the first, as a FANUC controller does.
"""

from __future__ import annotations

import numpy as np

from gac_runtime.core.limits import JointLimits


class StreamCheck:
    def __init__(self, limits: JointLimits, dt: float, tolerance: float = 1e-6):
        self.V = np.asarray(limits.velocity, dtype=float) * (1.0 + tolerance)
        self.A = np.asarray(limits.acceleration, dtype=float) * (1.0 + tolerance)
        self.J = np.asarray(limits.jerk, dtype=float) * (1.0 + tolerance)
        self.dt = dt
        self.peak = {"velocity": 0.0, "acceleration": 0.0, "jerk": 0.0}  # the largest |value| / limit seen
        self.reset()

    def reset(self) -> None:
        """A new stream, at rest."""
        self.v = np.zeros_like(self.V)
        self.a = np.zeros_like(self.V)

    def feed(self, v, cycles: int = 1) -> str | None:
        v = np.asarray(v, dtype=float)
        h = max(1, int(cycles)) * self.dt
        a = (v - self.v) / h
        j = (a - self.a) / h
        self.v, self.a = v, a
        worst = None
        for name, x, lim in (("velocity", v, self.V), ("acceleration", a, self.A), ("jerk", j, self.J)):
            r = np.abs(x) / lim
            i = int(np.argmax(r))
            self.peak[name] = max(self.peak[name], float(r[i]))
            if r[i] > 1.0 and worst is None:
                worst = f"J{i + 1} {name} {abs(float(x[i])):.4g} over its limit {float(lim[i]):.4g}"
        return worst
