"""Hard ceilings: the most a user may set of each safety-relevant quantity, whatever the rest of the config allows.

A config passes its own checks (positive, ordered, finite) and then these: a gain bound of 1e6 N/m, a force stop at
1e308 N or a stale limit of 1e11 ticks is refused before anything moves, with one line naming the key, the value, the
ceiling and why it is there. The admittance law's own bound, its discrete stability at the configured inertia,
damping and period, is checked beside them (``runtime.config.RunConfig``): the refusal names both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gac_runtime.common.config import ConfigValueError
from gac_runtime.core.laws import discrete_spectral_radii, discrete_spectral_radius


@dataclass(frozen=True)
class Ceiling:
    limit: float
    unit: str
    why: str


CEILINGS: dict[str, Ceiling] = {
    "stiffness_translation": Ceiling(2e4, "N/m", "6x the paper's stiffest, 10^3.5 N/m"),
    "stiffness_rotation": Ceiling(2e3, "N m/rad", "5x the paper's stiffest, 10^2.6 N m/rad"),
    "damping_translation": Ceiling(1e4, "N s/m", "8 sqrt(k) at the translational stiffness ceiling is 1.1e3"),
    "damping_rotation": Ceiling(2e3, "N m s/rad", "8 sqrt(k) at the rotational stiffness ceiling is 358"),
    "force": Ceiling(1000.0, "N", "the cells here stop at 150 N, the torque studies at 1000 N; an arm's own force stop is "
                                  "the next line"),
    # in-process simulation only: the paper's study had no force stop (gac reproduce drops it with 1e6 N)
    "force_simulated": Ceiling(1e6, "N", "an in-process study without a force stop; a robot link's is 1000 N"),
    "tool_speed": Ceiling(0.25, "m/s", "ISO 10218-1's reduced speed"),
    "tool_speed_torque": Ceiling(2.0, "m/s", "a runaway guard, not a working speed"),
    "workspace": Ceiling(2.0, "m", "from the robot base: beyond the reach of any arm this runtime drives"),
    "stale_time": Ceiling(10.0, "s", "a link silent this long has lost the arm; a real controller stops far sooner"),
    "period": Ceiling(0.05, "s", "a 20 Hz contact loop; J519 cycles at 4 or 8 ms, FCI at 1 ms"),
    "time_limit": Ceiling(3600.0, "s", "an episode of an hour"),
    "gain_timeout": Ceiling(10.0, "s", "a lease outliving its sender by more is no lease"),
}


def check(key: str, values, kind: str) -> None:
    """Refuse (ConfigValueError on ``key``) any of ``values`` whose magnitude is over the ceiling of ``kind``."""
    c = CEILINGS[kind]
    a = np.abs(np.atleast_1d(np.asarray(values, dtype=float)))
    if np.any(a > c.limit):
        worst = float(a.max())
        raise ConfigValueError(key, f"{worst:g} {c.unit} is over its hard ceiling {c.limit:g} {c.unit} ({c.why})")


def max_stable_stiffness(m: float, dt: float, damping_factor: float) -> float:
    """The largest k at which one axis of the discrete law is stable with K_d = damping_factor sqrt(k) (bisection)."""
    def stable(k):
        return discrete_spectral_radius(m, k, damping_factor * np.sqrt(k), dt) < 1.0

    lo, hi = 0.0, 1.0
    while stable(hi) and hi < 1e12:
        lo, hi = hi, hi * 4.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


def unstable_pair(m: float, dt: float, k_range, d_range) -> tuple[float, float, float] | None:
    """(k, K_d, spectral radius) of a pair in the box k_range x d_range (a damping override's) where one axis of the
    discrete law is unstable; None if stable throughout (a 16 x 16 grid in log space, its corners included)."""
    k, d = np.meshgrid(np.geomspace(k_range[0], k_range[1], 16), np.geomspace(d_range[0], d_range[1], 16), indexing="ij")
    k, d = k.ravel(), d.ravel()
    rho = discrete_spectral_radii(m, k, d, dt)  # all 256 in one eigvals call
    bad = np.flatnonzero(rho >= 1.0)
    if bad.size == 0:
        return None
    i = bad[0]  # the first in the grid's order, k outer
    return float(k[i]), float(d[i]), float(rho[i])
