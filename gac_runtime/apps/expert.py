"""The scripted expert: the paper's rule-based gain schedule on e_G, a stand-in for the human tuner.

Rules, first match wins (a = action, gains through h(a); a_xy, a_z, a_R as the paper's public code):
  1. far:      |e_p| > far_m                                        -> far_action
  2. approach: approach_band_m[0] < |e_z| < approach_band_m[1]      -> approach_action
  3. insert:   |e_z| < near_m and aligned                           -> insert_action
     aligned = tr(I - R_d^T R) < align_trace and |e_xy| < align_lateral_m
  4. align:    |e_z| < near_m, not aligned                          -> align_action
  5. else                                                           -> else_action
plus N(0, noise_std^2) on every component, clipped to +-noise_clip. Memoryless: a = f(e_G) + noise, which
is what behaviour cloning can learn. See docs/expert.md for what was changed from the paper's numbers.

``run_expert`` drives it over the gain channel, exactly as a person's tuner would.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from gac_runtime.core.mapping import ActionMapping
from gac_runtime.common.log import get_logger

log = get_logger(__name__)


def _a(xy: float, z: float, r: float) -> tuple[float, ...]:
    return (xy, xy, z, r, r, r)


@dataclass(frozen=True)
class ExpertConfig:
    far_m: float = 1.0
    approach_band_m: tuple[float, float] = (0.10, 0.30)
    near_m: float = 0.10
    align_trace: float = 5e-4
    align_lateral_m: float = 2e-4
    far_action: tuple[float, ...] = _a(-0.05, 4 / 15, 0.6)
    approach_action: tuple[float, ...] = _a(0.25, -0.8, 0.9)
    insert_action: tuple[float, ...] = _a(0.5, 2 / 3, 0.9)
    align_action: tuple[float, ...] = _a(0.5, -0.95, 0.9)
    else_action: tuple[float, ...] = _a(0.1, -2 / 3, 0.8)
    noise_std: float = 0.05
    noise_clip: float = 0.99


@dataclass
class ScriptedExpert:
    cfg: ExpertConfig = field(default_factory=ExpertConfig)
    seed: int = 0

    def __post_init__(self):
        self.rng = np.random.default_rng(self.seed)
        self._actions = {k: np.array(getattr(self.cfg, f"{k}_action")) for k in ("far", "approach", "insert", "align", "else")}
        self.rule = "else"

    def clean_action(self, e_G: np.ndarray) -> np.ndarray:
        c = self.cfg
        e_p, e_R = e_G[:3], e_G[3:]
        ez = abs(e_p[2])
        lateral = float(np.hypot(e_p[0], e_p[1]))
        # tr(I - R_d^T R) = 3 - tr(R_d^T R) = 2 (1 - cos th); |e_R| = 2 sin th gives it without R
        s = min(1.0, float(np.linalg.norm(e_R)) / 2.0)
        trace = 2.0 * (1.0 - np.sqrt(1.0 - s * s))
        if np.linalg.norm(e_p) > c.far_m:
            self.rule = "far"
        elif c.approach_band_m[0] < ez < c.approach_band_m[1]:
            self.rule = "approach"
        elif ez < c.near_m and trace < c.align_trace and lateral < c.align_lateral_m:
            self.rule = "insert"
        elif ez < c.near_m:
            self.rule = "align"
        else:
            self.rule = "else"
        return self._actions[self.rule]

    def action(self, e_G: np.ndarray) -> np.ndarray:
        a = self.clean_action(np.asarray(e_G, dtype=float))
        if self.cfg.noise_std > 0:
            a = a + self.rng.normal(0.0, self.cfg.noise_std, 6)
        return np.clip(a, -self.cfg.noise_clip, self.cfg.noise_clip)


class ExpertSchedule:
    """The expert as a base gain source inside the runtime (same clamps and slew as the UDP path)."""

    input = "gcev"
    name = "ExpertSchedule"

    def __init__(self, expert: ScriptedExpert, mapping: ActionMapping):
        self.expert, self.mapping = expert, mapping
        self.index = 0

    def reset(self) -> None:
        pass

    @property
    def phase(self) -> str:
        return self.expert.rule

    def stiffness(self, e_G, t):
        return self.mapping.gains(self.expert.action(e_G))


def run_expert(client, expert: ScriptedExpert, mapping: ActionMapping, *, rate_hz: float = 1000.0,
               idle_exit_s: float | None = None, stop=None) -> dict:
    """Answer every telemetry packet with the expert's gains. Returns counts when it stops."""
    client.subscribe(rate_hz)
    sent = 0
    last_tick = -1
    last_rx = time.monotonic()
    last_sub = last_rx
    while stop is None or not stop.is_set():
        t = client.telemetry(0.2)
        now = time.monotonic()
        if now - last_sub > (2.0 if last_tick >= 0 else 0.2):  # renew within the TTL; retry fast until it flows
            client.subscribe(rate_hz)
            last_sub = now
        if t is None:
            if idle_exit_s is not None and now - last_rx > idle_exit_s:
                break
            continue
        last_rx = now
        if t.tick == last_tick:
            continue
        last_tick = t.tick
        k = mapping.gains(expert.action(np.array(t.e_G)))
        client.set(k[:3], k[3:])
        sent += 1
    return {"gain_packets": sent}
