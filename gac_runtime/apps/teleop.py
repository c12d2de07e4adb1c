"""`gac teleop`: the live tuner a person uses during demonstrations, in the terminal.

``TeleopModel`` is the tuner without a terminal: keys in, gain packets out, telemetry in, screen lines out.
``run_tui`` is a thin curses view over it; tests drive the model's ``key`` input directly.

Keys (as the paper's action mapping: K_p x,y together, z apart, K_R together; log-scale steps):
  x / X  K_p x,y down / up      z / Z  K_p z down / up      r / R  K_R down / up
  1..9   presets (configs/teleop.yaml)      h  hold the applied gains      d  hand back to the schedule/policy
  space  start / stop recording             s / f  mark the episode success / failure      q  quit
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from gac_runtime.common.config import ConfigValueError
from gac_runtime.transport.gain_client import GainClient
from gac_runtime.core.mapping import ActionMapping
from gac_runtime.control.schema import FixedGainsConfig
from gac_runtime.transport import gain_protocol as GP


@dataclass(frozen=True)
class PresetConfig:
    name: str
    gains: FixedGainsConfig


@dataclass(frozen=True)
class WebConfig:
    """`gac teleop --web`: where the page is served (apps/webtuner.py)."""

    host: str = "127.0.0.1"  # loopback: only this machine's browser reaches the page
    port: int = 8765  # 0: any free port (the printed address says which)
    push_hz: float = 30.0  # telemetry to the page at most this often (the plots want >= 20 Hz)

    def __post_init__(self):
        if not 0 <= self.port <= 65535:
            raise ConfigValueError("port", f"must be in 0..65535, got {self.port}")
        if not 1.0 <= self.push_hz <= 200.0:
            raise ConfigValueError("push_hz", f"must be in [1, 200] Hz, got {self.push_hz}")


@dataclass(frozen=True)
class TeleopConfig:
    step_decades: float = 0.1  # one key press multiplies a gain by 10^step
    heartbeat_s: float = 0.2  # resend the request this often (the runtime's channel times out after 1 s)
    telemetry_hz: float = 30.0
    presets: tuple[PresetConfig, ...] = field(default_factory=tuple)
    web: WebConfig = field(default_factory=WebConfig)

    def __post_init__(self):
        if not 0 < self.step_decades <= 1:
            raise ConfigValueError("step_decades", f"must be in (0, 1], got {self.step_decades}")
        if len(self.presets) > 9:
            raise ConfigValueError("presets", "at most 9 presets (keys 1..9)")


class TeleopModel:
    def __init__(self, client: GainClient, mapping: ActionMapping, cfg: TeleopConfig = TeleopConfig(), initial=None):
        self.client = client
        self.mapping = mapping
        self.cfg = cfg
        self.requested = np.array(mapping.gains(np.zeros(6)) if initial is None else initial, dtype=float)
        self._follow_applied = initial is None  # until the operator drives, the requested gains are the applied ones
        self.recording = False
        self._record_pending = (False, 0.0)  # (what was asked, until when telemetry may still disagree)
        self.message = "ready: x/X z/Z r/R step gains, 1-9 presets, space record, s/f mark, h hold, d defaults, q quit"
        self.telemetry: GP.Telemetry | None = None
        self.quit = False
        self.active = False  # has this tuner sent gains yet
        self._last_send = 0.0
        self._last_sub = 0.0
        self.client.subscribe(cfg.telemetry_hz)

    # ------------------------------------------------------------------ actions (the terminal's keys and the web page's controls)
    def _send(self) -> None:
        self.client.set(self.requested[:3], self.requested[3:])
        self.active = True
        self._last_send = time.monotonic()

    def set_gains(self, k) -> None:
        """Request the stiffness diagonal k = [kp1, kp2, kp3, kr1, kr2, kr3] (a lease the heartbeat renews)."""
        k = np.asarray(k, dtype=float)
        if k.shape != (6,) or not np.all(np.isfinite(k)) or np.any(k <= 0.0):
            raise ValueError(f"gains: six finite values > 0 are accepted, got {np.asarray(k).tolist()}")
        self.requested = k.copy()
        self._send()

    def preset(self, i: int) -> None:
        """Preset i (0-based) of configs/teleop.yaml."""
        if not 0 <= i < len(self.cfg.presets):
            self.message = f"no preset {i + 1}"
            return
        p = self.cfg.presets[i]
        self.set_gains(p.gains.stiffness(self.mapping))
        self.message = f"preset {p.name}"

    def record(self, on: bool) -> None:
        """Start (or stop) recording; on an operator-paced runtime the start also starts the waiting episode."""
        if on:
            self.client.record_start()
        else:
            self.client.record_stop()
        self.recording = on
        self._record_pending = (on, time.monotonic() + 1.0)  # telemetry sent before the runtime saw it says otherwise
        self.message = "recording started" if on else "recording stopped"

    def mark(self, success: bool) -> None:
        """The operator's verdict on the episode being recorded, or else on the one recorded last."""
        self.client.mark(success)
        which = "the episode being recorded" if self.recording else "the episode recorded last (if any)"
        self.message = f"{which} marked {'SUCCESS' if success else 'FAILURE'}"

    def hold(self) -> None:
        """Keep the applied gains until changed or released: a persistent hold, no heartbeat renews it."""
        self.client.hold(persist=True)
        self.active = False
        self.message = "holding the applied gains (until changed, or 'd')"

    def release(self) -> None:
        """Hand the gains back to the base source (the schedule or policy)."""
        self.client.defaults()
        self.active = False
        self.message = "gains handed back to the schedule / policy"

    def key(self, ch: str) -> None:
        """One key press."""
        if ch in ("x", "X", "z", "Z", "r", "R"):
            idx, what, unit = {"x": ([0, 1], "K_p x,y", "N/m"), "z": ([2], "K_p z", "N/m"),
                               "r": ([3, 4, 5], "K_R", "N m/rad")}[ch.lower()]
            k = self.requested.copy()
            k[idx] *= 10.0 ** (self.cfg.step_decades if ch.isupper() else -self.cfg.step_decades)
            self.set_gains(k)
            self.message = f"{what} -> {k[idx[0]]:.4g} {unit}"
        elif ch.isdigit() and ch != "0":
            self.preset(int(ch) - 1)
        elif ch == " ":
            self.record(not self.recording)
        elif ch in ("s", "f"):
            self.mark(ch == "s")
        elif ch == "h":
            self.hold()
        elif ch == "d":
            self.release()
        elif ch == "q":
            self.quit = True
        else:
            self.message = f"unknown key {ch!r}"

    # ------------------------------------------------------------------ time
    def tick(self, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        if self.active and now - self._last_send >= self.cfg.heartbeat_s:
            self._send()
        if now - self._last_sub >= 2.0:
            self.client.subscribe(self.cfg.telemetry_hz)
            self._last_sub = now
        t = self.client.telemetry(0.0)
        if t is not None:
            self.telemetry = t
            rec = bool(t.flags & GP.TelemetryFlags.RECORDING)
            want, until = self._record_pending
            if rec == want or now > until:  # the runtime's word, once it has seen the request (or it never came)
                self.recording = rec
                self._record_pending = (rec, 0.0)
            if self._follow_applied and not self.active:  # the first key press steps from what is applied now
                self.requested = np.array(t.kp + t.kr, dtype=float)

    # ------------------------------------------------------------------ view
    def lines(self) -> list[str]:
        f = lambda v: " ".join(f"{x:9.4g}" for x in v)  # noqa: E731
        out = ["gac teleop - live gains over UDP", ""]
        t = self.telemetry
        out.append(f"requested   K_p {f(self.requested[:3])}   K_R {f(self.requested[3:])}")
        if t is None:
            out.append("applied     (no telemetry yet: is the runtime running on this port?)")
        else:
            out.append(f"applied     K_p {f(t.kp)}   K_R {f(t.kr)}   source {t.source}")
            out.append(f"damping     K_d {f(t.kd)}")
            flags = []
            if t.flags & GP.TelemetryFlags.CLAMPED:
                flags.append(f"CLAMPED (asked K_p {f(t.req_kp)} K_R {f(t.req_kr)})")
            if t.flags & GP.TelemetryFlags.SLEWING:
                flags.append("slewing")
            if t.flags & GP.TelemetryFlags.TIMED_OUT:
                flags.append("TIMED OUT -> safe gains")
            out.append("state       " + (", ".join(flags) if flags else "ok"))
            out.append(f"e_G         p {f(np.array(t.e_G[:3]) * 1e3)} mm   R {f(t.e_G[3:])}")
            out.append(f"wrench      F {f(t.wrench[:3])} N   T {f(t.wrench[3:])} N m")
            out.append(f"robot       tick {t.tick}  seq {t.robot_seq}  t {t.time_s:.2f} s  status 0x{t.status:02x}  last gain seq {t.last_gain_seq}")
            rej = {k: v for k, v in t.counters.items() if k not in ("accepted", "clamped", "timeouts") and v}
            out.append(f"packets     accepted {t.counters.get('accepted', 0)}  clamped {t.counters.get('clamped', 0)}  "
                       f"rejected {rej if rej else 0}  timeouts {t.counters.get('timeouts', 0)}")
        out.append(f"recording   {'ON' if self.recording else 'off'}")
        if self.cfg.presets:
            out.append("presets     " + "  ".join(f"{i + 1}:{p.name}" for i, p in enumerate(self.cfg.presets)))
        out += ["", self.message]
        return out


def run_tui(model: TeleopModel) -> None:
    """The curses view: 20 Hz redraw, keys to the model."""
    import curses

    def main(scr):
        curses.curs_set(0)
        scr.timeout(50)
        while not model.quit:
            ch = scr.getch()
            if ch != -1 and 0 <= ch < 256:
                model.key(chr(ch))
            model.tick()
            scr.erase()
            h, w = scr.getmaxyx()
            for i, line in enumerate(model.lines()[: h - 1]):
                scr.addnstr(i, 0, line, w - 1)
            scr.refresh()

    curses.wrapper(main)
