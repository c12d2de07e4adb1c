"""The emulator process (`gac emulator`): the emulated controller behind the UDP protocol.

realtime: the robot is the clock. Every cycle it sends a status to the session's client, collects commands
          until the cycle ends, then applies the one answering that status (or none) and steps the physics.
lockstep: one cycle per valid command: START -> status 0; each command answering the latest status ->
          one cycle -> the next status. No command for ``lockstep_timeout_s`` -> watchdog stop.

Garbage, wrongly-versioned and foreign packets are counted and ignored. START from any address opens a
session (a new episode, start pose re-sampled); STOP or a last command ends it.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Literal

from gac_runtime.common.config import ConfigValueError
from gac_runtime.emulator.config import EmulatorConfig
from gac_runtime.emulator.controller import EmulatedController
from gac_runtime.emulator.fci_server import FciEmulatorConfig
from gac_runtime.emulator.netft_server import NetFtServerConfig
from gac_runtime.emulator.stream_motion_server import StreamMotionEmulatorConfig
from gac_runtime.emulator.ur_server import UrEmulatorConfig
from gac_runtime.common.log import get_logger
from gac_runtime.common.signals import stop_signals
from gac_runtime.common.timing import Rate, TickStats
from gac_runtime.transport import protocol as P
from gac_runtime.transport.udp import drain, open_udp, wait_readable

log = get_logger(__name__)


@dataclass(frozen=True)
class ServerConfig:
    host: str = "127.0.0.1"
    port: int = 60015
    mode: Literal["realtime", "lockstep"] = "realtime"
    # poll for the next command this long before sleeping in select() (lockstep: from each wait's start; realtime: from
    # each status, while the cycle has no command yet). A sleeping process is woken by the
    # kernel when the datagram comes (slow, and the sender's sendto pays for the wake-up); a polling
    # one is not. Worth it when the client has a core of its own (one emulator-runtime pair per two cores); with
    # more processes than cores the polling takes the CPU the others need. 0: off.
    spin_s: float = 0.0

    def __post_init__(self):
        if not 0 <= self.port <= 65535:
            raise ConfigValueError("port", f"must be a port number, got {self.port}")
        if not 0.0 <= self.spin_s <= 1.0:
            raise ConfigValueError("spin_s", f"must be 0..1 s, got {self.spin_s}")


@dataclass(frozen=True)
class EmulatorProcessConfig:
    """configs/emulator.yaml: the emulator process."""

    robot: str = "lrmate200id7l"
    task: str | None = "default"  # task whose hole is in the scene and whose start poses are sampled; null: no hole
    seed: int = 0  # start pose of session i is drawn from (seed, i)
    protocol: Literal["gac", "stream-motion", "franka", "ur", "udp", "fci", "rtde"] = "gac"  # the link it speaks (udp, fci, rtde: other names)
    ft: Literal["none", "rdt", "status"] = "none"  # also stream the sensor as a Net F/T box (rdt), or in the v4 status
    server: ServerConfig = field(default_factory=ServerConfig)
    controller: EmulatorConfig = field(default_factory=EmulatorConfig)
    stream_motion: StreamMotionEmulatorConfig = field(default_factory=StreamMotionEmulatorConfig)
    fci: FciEmulatorConfig = field(default_factory=FciEmulatorConfig)  # the emulated FR3's FCI (protocol franka)
    ur: UrEmulatorConfig = field(default_factory=UrEmulatorConfig)  # the emulated UR controller (protocol ur / rtde)
    netft: NetFtServerConfig = field(default_factory=NetFtServerConfig)

    def __post_init__(self):
        if self.ft == "status" and self.protocol != "stream-motion":
            raise ConfigValueError("ft", "'status' puts the wrench in the Stream Motion v4 status: needs protocol stream-motion")
        if self.server.spin_s and self.protocol != "gac":
            raise ConfigValueError("server.spin_s", f"polling is for the gac protocol's server (got protocol {self.protocol}): "
                                                    "use --protocol gac, or 0")


class EmulatorServer:
    RETRY_WINDOW_S = 1.0  # a START from the session's own client within this of the session's start is a late retry

    def __init__(self, controller: EmulatedController, cfg: ServerConfig = ServerConfig(), viewer: bool = False, netft=None):
        self.controller = controller
        self.cfg = cfg
        self.netft = netft  # an emulated Net F/T box streaming the same sensor, or None
        self.sock = open_udp(cfg.host, cfg.port)  # no SO_REUSEADDR: a port in use fails here ("cannot bind")
        self.address = self.sock.getsockname()
        self.client: tuple[str, int] | None = None
        self.client_version = P.VERSION
        self.rx = Counter()
        self.tx_status = 0
        self.sessions_done = 0
        self._stop = False
        self._max_sessions: int | None = None
        self._late: TickStats | None = None
        self._overruns = 0
        self._buf = bytearray(P.MAX_PACKET + 64)
        self._viewer = self._open_viewer() if viewer else None

    # ------------------------------------------------------------------ helpers
    def _open_viewer(self):
        if not os.environ.get("DISPLAY"):
            log.warning("emulator_viewer_unavailable", reason="no DISPLAY")
            return None
        try:
            import mujoco.viewer

            return mujoco.viewer.launch_passive(self.controller.physics.model, self.controller.physics.data)
        except Exception as e:  # noqa: BLE001 - the viewer is optional
            log.warning("emulator_viewer_unavailable", reason=str(e))
            return None

    def request_stop(self, *_):
        self._stop = True

    def _send_status(self, status: P.Status) -> None:
        if self.client is None:
            return
        if status.version != self.client_version:
            status = dataclasses.replace(status, version=self.client_version)
        self._reply(P.encode_status(status), self.client)
        self.tx_status += 1

    def _reply(self, data: bytes, addr) -> None:
        try:
            self.sock.sendto(data, addr)
        except OSError as e:
            self.rx[f"send_error_{e.errno}"] += 1

    def _receive(self):
        """Drain the socket; yields decoded packets with their source, counting what is not usable."""
        for data, addr in drain(self.sock, self._buf, self.rx):
            pkt = P.try_decode(data)
            if isinstance(pkt, P.ProtocolError):
                name = type(pkt).__name__
                self.rx[name] += 1
                if self.rx[name] <= 3:
                    log.warning("emulator_bad_packet", error=str(pkt), source=f"{addr[0]}:{addr[1]}", bytes=len(data))
                continue
            yield pkt, addr

    def _handle_control(self, pkt, addr) -> bool:
        """START/STOP handling; returns True when the packet was one of them."""
        if isinstance(pkt, P.Start):
            self.rx["start"] += 1
            if self._max_sessions is not None and self.sessions_done >= self._max_sessions:
                self.rx["start_refused_done"] += 1  # served the sessions it was started for
                return True
            if self.controller.active and addr != self.client:
                self.rx["start_refused_busy"] += 1  # one client at a time: a second one cannot take over
                if self.rx["start_refused_busy"] <= 3:
                    log.warning("emulator_start_refused", source=f"{addr[0]}:{addr[1]}", reason="a session is active")
                if pkt.version >= 2:
                    self._reply(P.encode_busy(pkt.version), addr)
                return True
            c = self.controller
            if c.active and (c.last_valid_cycle < 0 or c.cycle_index * c.cfg.cycle_s < self.RETRY_WINDOW_S):
                # the client's START retries can cross the first status (and arrive late): never restart a young
                # session (seq would go back to 0 under the client's feet)
                self.rx["start_duplicate"] += 1
                return True
            if c.active:  # its client commanded this session for a while and starts anew: its LAST/STOP were lost
                self.rx["start_restarts_session"] += 1
                self._end_session("restarted by its client")
            self.client = addr
            self.client_version = pkt.version  # every reply of the session speaks the client's version
            status = self.controller.start_session()
            log.info("emulator_client", client=f"{addr[0]}:{addr[1]}", mode=self.cfg.mode)
            if self.cfg.mode == "lockstep":
                self._send_status(status)
            return True
        if isinstance(pkt, P.Stop):
            self.rx["stop"] += 1
            if addr == self.client and self.controller.active:
                self._end_session("stop packet")
            return True
        if not isinstance(pkt, (P.Command, P.TorqueCommand)):  # a robot's packet (STATUS, BUSY) sent to the robot
            self.rx["unexpected_" + type(pkt).__name__.lower()] += 1
            return True
        return False

    def _end_session(self, why: str) -> None:
        self.controller.end_session()
        self.sessions_done += 1
        log.info("emulator_session_closed", why=why, sessions_done=self.sessions_done)

    def _sync_viewer(self):
        if self._viewer is not None:
            try:
                self._viewer.sync()
            except Exception:  # noqa: BLE001
                self._viewer = None

    # ------------------------------------------------------------------ loops
    def serve(self, max_sessions: int | None = None, max_duration_s: float | None = None) -> dict:
        """Run until stopped (signal), ``max_sessions`` sessions ended, or ``max_duration_s`` passed."""
        self._max_sessions = max_sessions
        t_end = None if max_duration_s is None else time.monotonic() + max_duration_s
        log.info("emulator_listening", host=self.address[0], port=self.address[1], mode=self.cfg.mode,
                 cycle_s=self.controller.cfg.cycle_s, physics_step_s=self.controller.physics_step_s,
                 task=None if self.controller.task is None else self.controller.task.name)
        try:
            with stop_signals(self.request_stop):
                if self.cfg.mode == "realtime":
                    self._serve_realtime(max_sessions, t_end)
                else:
                    self._serve_lockstep(max_sessions, t_end)
        finally:
            self.sock.close()
            if self.netft is not None:
                self.netft.close()
            if self._viewer is not None:
                self._viewer.close()
        summary = {"protocol": "gac", "controller": self.controller.counters.as_dict(), "rx": dict(self.rx), "tx_status": self.tx_status,
                   "sessions_done": self.sessions_done}
        if self.netft is not None:
            summary["netft"] = dict(self.netft.rx)
        if self._late is not None:
            summary["cycle_late_us"] = self._late.summary()["wake_late_us"]
            summary["cycle_overruns"] = self._overruns
        log.info("emulator_exit", **summary)
        return summary

    def _done(self, max_sessions, t_end) -> bool:
        if self._stop:
            return True
        if max_sessions is not None and self.sessions_done >= max_sessions and not self.controller.active:
            return True
        return t_end is not None and time.monotonic() >= t_end

    def _serve_realtime(self, max_sessions, t_end) -> None:
        c = self.controller
        rate = Rate(c.cfg.cycle_s, spin_s=0.0)
        self._late = TickStats(1 << 16)
        spin_ns = int(self.cfg.spin_s * 1e9)
        rate.start()
        while not self._done(max_sessions, t_end):
            if c.active:
                self._send_status(c.status())
            sent_ns = time.perf_counter_ns()
            cycle_cmd: P.Command | None = None
            deadline = rate.next_deadline_ns
            while True:
                for pkt, addr in self._receive():
                    if self._handle_control(pkt, addr):
                        continue
                    if addr != self.client or not c.active:
                        self.rx["foreign_command"] += 1
                        continue
                    self.rx["command"] += 1
                    # keep the command answering this cycle's status; otherwise the newest one
                    if cycle_cmd is None or pkt.seq == c.seq or (cycle_cmd.seq != c.seq and pkt.seq > cycle_cmd.seq):
                        if cycle_cmd is not None:
                            self.rx["command_superseded"] += 1
                        cycle_cmd = pkt
                remaining = (deadline - time.perf_counter_ns()) * 1e-9
                if remaining <= 0:
                    break
                # poll for the cycle's command spin_s after the status (the client's send wakes nobody), then sleep
                poll = spin_ns - (time.perf_counter_ns() - sent_ns) if cycle_cmd is None and spin_ns and c.active else 0
                wait_readable([self.sock], remaining, poll)
            late = rate.wait()
            if self.netft is not None:
                self.netft.poll()
                if not c.active:
                    c.sense()
                    self.netft.publish()
            if c.active:
                self._late.add(0, late)
                if late > rate.period_ns // 2:
                    self._overruns += 1
                was_active = True
                c.advance(cycle_cmd)
                if self.netft is not None:
                    self.netft.publish()
                if was_active and not c.active:  # the last command ended the session
                    self.sessions_done += 1
                    log.info("emulator_session_closed", why="last command", sessions_done=self.sessions_done)
                elif c.session_expired():  # stopped, and its client silent: a lost STOP must not wedge the robot
                    self._end_session("expired: stopped and no command")
                self._sync_viewer()

    def _serve_lockstep(self, max_sessions, t_end) -> None:
        c = self.controller
        last_valid = time.monotonic()
        spin_ns = int(self.cfg.spin_s * 1e9)
        while not self._done(max_sessions, t_end):
            timeout = 0.1
            if c.active:
                timeout = max(0.0, min(0.1, last_valid + c.cfg.lockstep_timeout_s - time.monotonic()))
            socks = [self.sock] if self.netft is None else [self.sock, self.netft.sock]
            r = wait_readable(socks, timeout, spin_ns if c.active else 0)
            if self.netft is not None and self.netft.sock in r:
                self.netft.poll()
                r = [x for x in r if x is not self.netft.sock]
                if not r:
                    continue
            if not r:
                if c.active and time.monotonic() - last_valid >= c.cfg.lockstep_timeout_s:
                    # the client went silent: run the watchdog's cycles, then report the stop
                    for _ in range(c.cfg.watchdog_cycles + int(1.0 / c.cfg.cycle_s)):
                        c.advance(None)
                        if c.bits.stopped and not c.physics.qdot.any():
                            break
                    self._send_status(c.status())
                    self._end_session("lockstep timeout")
                continue
            for pkt, addr in self._receive():
                if self._handle_control(pkt, addr):
                    last_valid = time.monotonic()
                    continue
                if addr != self.client or not c.active:
                    self.rx["foreign_command"] += 1
                    continue
                self.rx["command"] += 1
                if pkt.seq != c.seq:
                    self.rx["command_out_of_step"] += 1
                    continue
                last_valid = time.monotonic()
                status = c.cycle(pkt)
                if self.netft is not None:
                    self.netft.poll()
                    self.netft.publish()
                self._send_status(status)
                if not c.active:
                    self.sessions_done += 1
                    log.info("emulator_session_closed", why="last command", sessions_done=self.sessions_done)
                self._sync_viewer()


def serve_gac(controller: EmulatedController, cfg: EmulatorProcessConfig, netft=None, viewer: bool = False) -> EmulatorServer:
    """The gac protocol's side of `gac emulator` (robots/registry.py names it)."""
    return EmulatorServer(controller, cfg.server, viewer=viewer, netft=netft)

