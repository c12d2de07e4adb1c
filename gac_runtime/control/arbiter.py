"""Live gains: the arbiter every gain passes through, and the gain channel's settings.

Each tick the ``GainArbiter`` picks a target stiffness: the base source (schedule or policy) until a valid
GAIN packet arrives; then the packet's (an operator's hand beats the policy) until DEFAULTS gives control
back, or the channel goes silent for ``timeout_s`` (then the configured safe gains). Every target, whatever
its source, is clamped into the configured bounds and approached by a first-order filter (franka_ros style),
so a jump in a request is no jump in force.

The ``GainServer`` (gac_runtime.runtime.gain_server) owns the socket: it drains at most ``max_packets_per_tick`` datagrams per tick, drops
(and counts) malformed, unauthenticated, foreign (allow-list), replayed (seq not increasing) and non-finite
packets, and streams TELEMETRY (what is applied, not what was asked) to subscribers at their rate.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from gac_runtime.common.config import ConfigValueError
from gac_runtime.common.config import positive as _positive
from gac_runtime.common.log import get_logger
from gac_runtime.control import ceilings
from gac_runtime.control.schema import FixedGainsConfig, Vec3, Vec6
from gac_runtime.core import kernels as K
from gac_runtime.core.mapping import PAPER_MAPPING, ActionMapping
from gac_runtime.transport import gain_protocol as GP

_K_LO, _K_HI = (tuple(float(v) for v in b) for b in PAPER_MAPPING.bounds())

log = get_logger(__name__)


@dataclass(frozen=True)
class GainBoundsConfig:
    """Per-axis bounds every applied gain is clamped into. Defaults: the image of h on [-1, 1]^6."""

    kp_min: Vec3 = _K_LO[:3]  # N/m
    kp_max: Vec3 = _K_HI[:3]
    kr_min: Vec3 = _K_LO[3:]  # N m/rad
    kr_max: Vec3 = _K_HI[3:]
    kd_min: Vec6 = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)  # bounds of a damping override
    # the law's explicit update is unstable beyond K_d = 2 M / dt (1000 and 250 at the shipped M and dt): inside it
    kd_max: Vec6 = (900.0, 900.0, 900.0, 200.0, 200.0, 200.0)

    def __post_init__(self):
        for lo, hi, name in ((self.kp_min, self.kp_max, "kp_min"), (self.kr_min, self.kr_max, "kr_min"), (self.kd_min, self.kd_max, "kd_min")):
            _positive(name, lo)
            _positive(name.replace("min", "max"), hi)  # finite too: a NaN bound would make every gain NaN
            if any(a > b for a, b in zip(lo, hi)):
                raise ConfigValueError(name, f"each minimum must be <= its maximum ({list(lo)} vs {list(hi)})")
        ceilings.check("kp_max", self.kp_max, "stiffness_translation")
        ceilings.check("kr_max", self.kr_max, "stiffness_rotation")
        ceilings.check("kd_max", self.kd_max[:3], "damping_translation")
        ceilings.check("kd_max", self.kd_max[3:], "damping_rotation")

    def k_min(self) -> np.ndarray:
        return np.array(self.kp_min + self.kr_min)

    def k_max(self) -> np.ndarray:
        return np.array(self.kp_max + self.kr_max)


@dataclass(frozen=True)
class GainChannelConfig:
    enabled: bool = True
    host: str = "127.0.0.1"  # loopback unless configured otherwise
    port: int = 60020
    allow: tuple[str, ...] = ()  # sender IP addresses accepted; empty = any
    hmac_key_file: str | None = None  # HMAC-SHA256 key, whole file; or:
    hmac_key_env: str | None = None  # the name of an environment variable holding it
    timeout_s: float = 1.0  # no valid GAIN for this long after the last one -> safe gains
    slew_tau_s: float = 0.1  # time constant of the first-order approach to a new target
    bounds: GainBoundsConfig = field(default_factory=GainBoundsConfig)
    safe: FixedGainsConfig = field(default_factory=lambda: FixedGainsConfig(action=(0.0, 0.0, -0.5, 0.3, 0.3, 0.3)))
    max_packets_per_tick: int = 2048  # datagrams read per tick at most (a flood is drained, not left to crowd the socket)
    # and for this long at most (null: half the control period, the idle part after the command left): the channel's
    # work per tick is bounded in time too
    max_poll_s: float | None = None
    per_sender_per_tick: int = 4  # of them, decoded and checked per sender at most; a sender's surplus is dropped unread
    # a sender whose packets fail their HMAC (or do not parse) this many times in a row is ignored for ignore_s: its
    # datagrams are read and dropped unread (a wrong-key flood from many ports costs a read each, no HMAC)
    bad_before_ignore: int = 8
    ignore_s: float = 1.0
    receive_buffer_bytes: int = 1 << 21
    max_subscribers: int = 8
    max_telemetry_hz: float = 1000.0
    subscription_ttl_s: float = 10.0  # a subscriber renews within this or is dropped
    wait_for_first_gain_s: float | None = None  # hold still before control until a GAIN arrives (collection); null: don't

    def __post_init__(self):
        if not 0 <= self.port <= 65535:
            raise ConfigValueError("port", f"must be a port number, got {self.port}")
        _positive("timeout_s", self.timeout_s)
        ceilings.check("timeout_s", self.timeout_s, "gain_timeout")
        if self.slew_tau_s < 0:
            raise ConfigValueError("slew_tau_s", "must be >= 0")
        _positive("max_telemetry_hz", self.max_telemetry_hz)
        if self.max_packets_per_tick < 1 or self.per_sender_per_tick < 1 or self.bad_before_ignore < 1:
            raise ConfigValueError("max_packets_per_tick", "budgets must be >= 1")
        if self.max_poll_s is not None and not 0 < self.max_poll_s <= 0.05 or not 0 <= self.ignore_s <= 60:
            raise ConfigValueError("max_poll_s", f"max_poll_s in (0, 0.05] s and ignore_s in [0, 60] s, got "
                                                 f"{self.max_poll_s} and {self.ignore_s}")
        if self.hmac_key_file and self.hmac_key_env:
            raise ConfigValueError("hmac_key_file", "give hmac_key_file or hmac_key_env, not both")


class GainArbiter:
    """Target selection, clamping and slew limiting of the stiffness (and damping) applied each tick."""

    def __init__(self, cfg: GainChannelConfig, mapping: ActionMapping, dt: float, fast: bool = False):
        self.cfg = cfg
        self.fast = fast and K.AVAILABLE  # clamp, slew and damping in one compiled pass (same numbers)
        self.mapping = mapping
        self.k_min, self.k_max = cfg.bounds.k_min(), cfg.bounds.k_max()
        self.d_min, self.d_max = np.array(cfg.bounds.kd_min), np.array(cfg.bounds.kd_max)
        self.dt = dt
        self.alpha = 1.0 if cfg.slew_tau_s == 0 else dt / (cfg.slew_tau_s + dt)
        self.safe_k = self.clamp(cfg.safe.stiffness(mapping))[0]
        self.counters = Counter()
        self.reset()

    def reset(self) -> None:
        self.k = None  # applied stiffness (6)
        self.commanded: np.ndarray | None = None  # this tick's request before bounds and slew
        self.d_override = None  # applied damping override (6) or None
        self.source = "base"
        self.req_k = np.zeros(6)  # the last accepted request, before clamping
        self.udp_k: np.ndarray | None = None  # the clamped UDP target
        self.udp_d: np.ndarray | None = None
        self.last_seq = 0
        self.last_rx = 0.0
        self.clamped = False
        self.timed_out = False
        self.lease = True  # the UDP gains expire after timeout_s of silence (False: a PERSIST set, until replaced)
        self.gains_this_episode = 0

    def new_episode(self) -> None:
        """A new episode starts from the base source; replay protection (last seq) carries over."""
        last_seq, last_rx = self.last_seq, self.last_rx
        self.reset()
        self.last_seq, self.last_rx = last_seq, last_rx

    def clamp(self, k: np.ndarray) -> tuple[np.ndarray, bool]:
        c = np.clip(k, self.k_min, self.k_max)
        return c, bool(np.any(c != k))

    def on_gain(self, pkt: GP.Gain, now: float) -> None:
        """A validated GAIN packet (replay and sender checks done by the server)."""
        self.last_seq = pkt.seq
        self.last_rx = now
        self.timed_out = False
        self.gains_this_episode += 1
        self.counters["accepted"] += 1
        flags = pkt.flags
        if flags & GP.GainFlags.KEEP:
            return
        self.lease = not flags & GP.GainFlags.PERSIST
        if flags & GP.GainFlags.DEFAULTS:
            self.source, self.udp_k, self.udp_d = "base", None, None
            return
        if flags & GP.GainFlags.HOLD:
            if self.k is not None:
                self.source, self.udp_k = "hold", self.k.copy()
            return
        req = np.array(pkt.kp + pkt.kr)
        self.req_k = req
        self.udp_k, self.clamped = self.clamp(req)
        if self.clamped:
            self.counters["clamped"] += 1
        self.udp_d = np.clip(np.array(pkt.kd), self.d_min, self.d_max) if flags & GP.GainFlags.DAMPING else None
        self.source = "udp"

    def resolve(self, now: float) -> tuple[np.ndarray | None, np.ndarray | None]:
        """This tick's pick, the lease's timeout first: (the target stiffness, None for the base source's; the damping
        override's target or None)."""
        if self.source in ("udp", "hold") and self.lease and now - self.last_rx > self.cfg.timeout_s:
            self.source, self.udp_k, self.udp_d = "safe", None, None
            self.timed_out = True
            self.counters["timeouts"] += 1
            log.warning("gain_channel_timeout", silent_s=round(now - self.last_rx, 3), safe=np.round(self.safe_k, 2).tolist())
        return self.pick()

    def pick(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """``resolve``'s pick as things stand, nothing changed (a rehearsal's)."""
        target = None if self.source == "base" else self.safe_k if self.source == "safe" else self.udp_k
        return target, (self.udp_d if self.udp_d is not None and self.source == "udp" else None)

    def step(self, base_k: np.ndarray, now: float) -> tuple[np.ndarray, np.ndarray]:
        """The (stiffness, damping) to apply this tick."""
        target, d_target = self.resolve(now)
        if target is None:
            target = base_k  # clamped below (the bounds contain safe_k and udp_k already)
        # what the source commanded this tick, before the bounds and the slew (recorded as action_cmd)
        self.commanded = self.req_k if self.source == "udp" else target
        if self.fast and self.k is not None:
            self.k, d = self.k.copy(), np.empty(6)  # new arrays: what earlier ticks returned keeps its values
            K.slew_into(self.k, target, self.alpha, self.k_min, self.k_max, self.mapping.damping_factor, d)
        else:
            target, _ = self.clamp(target)
            self.k = target.copy() if self.k is None else self.k + self.alpha * (target - self.k)
            d = self.mapping.damping(self.k)
        if d_target is not None:
            self.d_override = d_target if self.d_override is None else self.d_override + self.alpha * (d_target - self.d_override)
            d = self.d_override
        else:
            self.d_override = None
        return self.k, d

    def applied(self, k: np.ndarray, d_override: np.ndarray | None, target: np.ndarray) -> None:
        """What ``step`` would have left, from a compiled tick (control.compiled) that computed it: the stiffness k,
        the damping override (None: none), and the stiffness it aimed for (the pick, or the base source's)."""
        self.k, self.d_override = k, d_override
        self.commanded = self.req_k if self.source == "udp" else target

    @property
    def slewing(self) -> bool:
        if self.k is None:
            return False
        target = self.udp_k if self.source in ("udp", "hold") else (self.safe_k if self.source == "safe" else None)
        return target is not None and bool(np.any(np.abs(target - self.k) > 1e-3 * np.maximum(1.0, target)))


