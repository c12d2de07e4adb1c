"""The emulated controller behind FANUC Stream Motion (J519): what a FANUC controller does, as FANUC's client expects.

Idle, it answers capability (get/set), threshold, command-position, GPIO and force-sensor packets. START streams
a status to the sender every cycle (realtime) or after each command (lockstep), sequence numbers from 1, replies
from the port the client sent to. Commands are joint positions (deg) answering the latest status; the
controller turns each into the servo's velocity for the cycle, after a configurable command-to-motion delay.
It stops with an alarm (robot_status in error, motion no longer possible) on any command whose velocity,
acceleration or jerk breaks its threshold tables, and so on a jump from the last commanded position; its
watchdog stops the arm when commands stop coming. A last command (is_last_command) ends motion; STOP ends the
stream. e-stop, teach-pendant and error bits can be set for tests (``StreamMotionEmulatorConfig``).
"""

from __future__ import annotations

import math
import select
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from gac_runtime.common.config import ConfigValueError
from gac_runtime.common.log import get_logger
from gac_runtime.common.signals import stop_signals
from gac_runtime.common.timing import Rate
from gac_runtime.emulator.controller import EmulatedController
from gac_runtime.emulator.stream_reference import StreamReference
from gac_runtime.core.limits import StreamCheck
from gac_runtime.transport import protocol as P
from gac_runtime.transport import stream_motion as S
from gac_runtime.transport.udp import drain, open_udp

log = get_logger(__name__)

_DEG = 180.0 / math.pi


@dataclass(frozen=True)
class StreamMotionEmulatorConfig:
    """What the emulated J519 controller offers and how it behaves."""

    version: int = 4  # available_version in the capability reply (4+: status with force)
    start_move: int = 0  # commands buffered before motion starts (adds to the delay)
    rob_status_use_tcp: int = 0  # status positions: 0 face plate, 1 TCP
    delay_s: float = 0.016  # command-to-motion delay: a missed command or two is bridged, not coasted (real: ~60 ms)
    filter_s: tuple[float, float] = (0.032, 0.032)  # the servo's two acc/dec filters (moving averages), s; 0: none
    max_cartesian_speed: int = 2000  # mm/s, in the threshold replies
    no_payload_factor: float = 1.25  # the no-payload tables are this much above the full-payload ones
    ft_in_status: bool = False  # v4 status carries the sensor's wrench (fs_type external)
    e_stopped: bool = False  # test switches: what the controller reports
    teach_pendant_enabled: bool = False
    in_error: bool = False
    after_last_s: float = 1.0  # after the last command, end the stream if no STOP comes within this

    def __post_init__(self):
        if self.version not in S.SUPPORTED_VERSIONS:
            raise ConfigValueError("version", f"expected one of {S.SUPPORTED_VERSIONS}, got {self.version}")
        if not 0 <= self.start_move <= 9:
            raise ConfigValueError("start_move", f"must be 0..9, got {self.start_move}")
        if not 0 <= self.delay_s <= 1.0:
            raise ConfigValueError("delay_s", f"must be in [0, 1] s, got {self.delay_s}")
        if len(self.filter_s) != 2 or not all(0.0 <= f <= 0.5 for f in self.filter_s):
            raise ConfigValueError("filter_s", f"expected two filter lengths in [0, 0.5] s, got {list(self.filter_s)}")
        if self.ft_in_status and self.version < 4:
            raise ConfigValueError("ft_in_status", "the force block needs version 4 or later")


def wpr_deg(R: np.ndarray) -> tuple[float, float, float]:
    """FANUC's W, P, R (deg) of a rotation: R = Rz(r) Ry(p) Rx(w)."""
    p = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    return math.degrees(math.atan2(R[2, 1], R[2, 2])), math.degrees(p), math.degrees(math.atan2(R[1, 0], R[0, 0]))


class StreamMotionServer:
    def __init__(self, controller: EmulatedController, host: str, port: int, mode: str = "realtime",
                 cfg: StreamMotionEmulatorConfig = StreamMotionEmulatorConfig(), netft=None):
        self.controller = controller
        controller.refuse_beyond_limits = False  # the J519 check below is the authority (on the commanded positions)
        self.cfg = cfg
        self.mode = mode
        self.sock = open_udp(host, port)
        self.address = self.sock.getsockname()
        self.netft = netft
        self.client: tuple | None = None
        self.rx = Counter()
        self.tx_status = 0
        self.sessions_done = 0
        self.alarms = 0
        self._stop = False
        self._buf = bytearray(S.MAX_PACKET + 64)
        self.start_move = cfg.start_move
        self.use_tcp = cfg.rob_status_use_tcp
        self.limits = controller.robot.joint_limits()
        self.check = StreamCheck(self.limits, controller.cfg.cycle_s, spacing="samples")  # J519 checks positions
        self._streaming = False
        self._last_at: float | None = None
        self._idle_t, self._idle_n = time.monotonic(), -1
        self._reset_stream()

    # ------------------------------------------------------------------ helpers
    def request_stop(self, *_):
        self._stop = True

    def _reset_stream(self) -> None:
        c = self.controller
        self.q_cmd = c.servo_reference()  # the commanded position: the measured one until a command says otherwise
        n = self.start_move + int(round(self.cfg.delay_s / c.cfg.cycle_s))
        self.ref = StreamReference(self.q_cmd, c.cycle_index, n, tuple(int(round(f / c.cfg.cycle_s)) for f in self.cfg.filter_s))
        self._last_cmd_cycle = -1
        self._cmd_this_cycle: S.Command | None = None
        self._last_seen = False
        self._status_sent = False  # a status of this stream has gone out
        self.check.reset()

    def _reply(self, data: bytes, addr) -> None:
        try:
            self.sock.sendto(data, addr)
        except OSError as e:
            self.rx[f"send_error_{e.errno}"] += 1

    def _tables(self, axis: int, kind: S.ThresholdKind) -> S.ThresholdReply:
        lim = {S.ThresholdKind.VELOCITY: self.limits.velocity, S.ThresholdKind.ACCELERATION: self.limits.acceleration,
               S.ThresholdKind.JERK: self.limits.jerk}[kind]
        full = lim[axis - 1] * _DEG if axis <= len(lim) else 0.0
        return S.ThresholdReply(self.cfg.version, axis, kind, self.cfg.max_cartesian_speed, 0, (full * self.cfg.no_payload_factor,) * 20,
                                (full,) * 20)

    def _capability(self, set_: bool) -> S.Capability:
        return S.Capability(set_, self.cfg.version, 1, int(round(self.controller.cfg.cycle_s * 1000)), self.start_move,
                            self.cfg.version, self.use_tcp)

    def _seq(self) -> int:
        return self.controller.seq + 1  # Stream Motion counts statuses from 1

    def status(self) -> S.StatusPacket:
        c = self.controller
        gs = c.status()  # the gac-protocol status of the same cycle: bits, q, wrench
        ph = c.physics
        g = ph.site_pose(ph.tool_site if self.use_tcp else ph.flange_site)
        w, p, r = wpr_deg(g[:3, :3])
        position = (g[0, 3] * 1e3, g[1, 3] * 1e3, g[2, 3] * 1e3, w, p, r)
        stopped = gs.bits.stopped
        status = S.Status.SYSTEM_READY
        blocked = self.cfg.e_stopped or self.cfg.teach_pendant_enabled or self.cfg.in_error or stopped
        if self._streaming and not blocked and not self._last_seen:
            status |= S.Status.MOTION_POSSIBLE
        if gs.bits & P.StatusBits.COMMAND_RECEIVED:
            status |= S.Status.COMMAND_RECEIVED
        if gs.bits & P.StatusBits.IN_MOTION:
            status |= S.Status.IN_MOTION
        robot = S.RobotStatusBits(0)
        if self.cfg.in_error or stopped:
            robot |= S.RobotStatusBits.IN_ERROR
        if self.cfg.teach_pendant_enabled:
            robot |= S.RobotStatusBits.TP_ENABLED
        if self.cfg.e_stopped:
            robot |= S.RobotStatusBits.E_STOPPED
        contact = S.ContactStop.STOP if gs.bits & P.StatusBits.PROTECTIVE_STOP else S.ContactStop.NONE
        force, fs = None, S.FS_UNAVAILABLE
        if self.cfg.version >= 4:
            force, fs = ((tuple(c.last_wrench.tolist()), S.FS_EXTERNAL) if self.cfg.ft_in_status else ((0.0,) * 6, S.FS_UNAVAILABLE))
        t_ms = int(c.cycle_index * c.cfg.cycle_s * 1000) // 2 * 2  # 2 ms resolution
        return S.StatusPacket(self.cfg.version, self._seq(), status, robot, contact, t_ms, position,
                             tuple(np.degrees(gs.q).tolist()), (0.0,) * 9, 1.0, force, fs)

    def _send_status(self) -> None:
        if self.client is not None:
            self._reply(S.encode_status(self.status()), self.client)
            self.tx_status += 1
            self._status_sent = True

    # ------------------------------------------------------------------ packets
    def _handle(self, pkt, addr) -> None:
        c = self.controller
        if isinstance(pkt, S.Capability):
            if pkt.set:
                self.start_move, self.use_tcp = pkt.start_move, pkt.rob_status_use_tcp
            self._reply(S.encode_capability(self._capability(pkt.set)), addr)
        elif isinstance(pkt, S.ThresholdRequest):
            self._reply(S.encode_threshold_reply(self._tables(pkt.axis, pkt.kind)), addr)
        elif isinstance(pkt, S.CommandPositionRequest):
            g = c.physics.site_pose(c.physics.flange_site)
            self._reply(S.encode_command_position_reply(S.CommandPositionReply(
                pkt.version, int(c.cycle_index * c.cfg.cycle_s * 1000), (g[0, 3] * 1e3, g[1, 3] * 1e3, g[2, 3] * 1e3, *wpr_deg(g[:3, :3])),
                tuple(np.degrees(self.q_cmd).tolist()))), addr)
        elif isinstance(pkt, S.GpioConfig):
            self._reply(S.encode_gpio_result(S.GpioResult(0, 0)), addr)
        elif isinstance(pkt, S.ForceSensorConfig):
            pass  # accepted: the emulated sensor needs no configuring
        elif isinstance(pkt, S.Start):
            if self._streaming and addr != self.client:
                self.rx["start_refused_busy"] += 1
                return
            if self._streaming:
                self.rx["start_duplicate"] += 1
                return
            self.client = addr
            c.start_session(arm_watchdog_on_first_command=True)
            self._streaming = True
            self._reset_stream()
            log.info("stream_motion_start", client=f"{addr[0]}:{addr[1]}", version=pkt.version, mode=self.mode)
            if self.mode == "lockstep":
                self._send_status()
        elif isinstance(pkt, S.Stop):
            if self._streaming and addr == self.client:
                self._end("stop packet")
        elif isinstance(pkt, S.Command):
            if not self._streaming or addr != self.client:
                self.rx["foreign_command"] += 1
                return
            self.rx["command"] += 1
            if pkt.seq != self._seq():
                self.rx["command_out_of_step"] += 1
                return
            self._cmd_this_cycle = pkt

    def _end(self, why: str) -> None:
        self.controller.end_session()
        self._streaming = False
        self.sessions_done += 1
        log.info("stream_motion_session_closed", why=why, sessions_done=self.sessions_done)

    # ------------------------------------------------------------------ one cycle
    def _cycle(self) -> None:
        """Apply this cycle's command (or none), advance the arm one cycle."""
        c = self.controller
        cmd, self._cmd_this_cycle = self._cmd_this_cycle, None
        dt = c.cfg.cycle_s
        gac_cmd = None
        if cmd is not None and not self._last_seen:
            q_new = np.radians(np.array(cmd.joint_deg[: c.robot.dof]))
            if cmd.motion:
                gap = 1 if self._last_cmd_cycle < 0 else c.cycle_index - self._last_cmd_cycle
                broke = self.check.feed((q_new - self.q_cmd) / (gap * dt), gap)
                if broke is not None and c.alarm_detail is None:
                    self.alarms += 1
                    c.alarm(f"command beyond the threshold tables: {broke}")
                self.q_cmd = q_new
            self._last_cmd_cycle = c.cycle_index
            self.ref.add(c.cycle_index, self.q_cmd)
            if cmd.last:
                self.ref.end()
                self._last_seen = True
                self._last_at = time.monotonic()
            gac_cmd = True
        # the target the servo tracks this cycle: the samples interpolated, coasting past the newest, filtered
        qdot = (self.ref.step(c.cycle_index) - c.servo_reference()) / dt
        if gac_cmd:
            c.advance(P.Command(c.seq, P.CommandFlags(0), qdot))
        else:
            if not c.bits.stopped:  # the reference still moves the arm while the client is silent, and to the last
                c.reference_velocity(qdot)
            c.advance(None)
        if self.netft is not None:
            self.netft.publish()
        if self._last_seen and (c.bits.stopped or np.all(np.abs(c.physics.qdot) < 1e-4)) \
                and self.ref.settled(c.cycle_index):
            if time.monotonic() - (self._last_at or 0.0) > self.cfg.after_last_s:
                self._end("no stop packet after the last command")
        elif self._streaming and c.session_expired():  # stopped, its client silent: a lost STOP wedges nothing
            self._end("expired: stopped and no command")
        elif self._streaming and self._last_cmd_cycle < 0 and c.cycle_index * c.cfg.cycle_s > c.cfg.session_expiry_s:
            self._end("expired: no command since START")  # a START that never commands holds the arm from nobody

    # ------------------------------------------------------------------ loops
    def _drain(self) -> None:
        for data, addr in drain(self.sock, self._buf, self.rx):
            pkt = S.try_decode_from_client(data)
            if isinstance(pkt, S.ProtocolError):
                name = type(pkt).__name__
                self.rx[name] += 1
                if self.rx[name] <= 3:
                    log.warning("stream_motion_bad_packet", error=str(pkt), source=f"{addr[0]}:{addr[1]}", bytes=len(data))
                continue
            self._handle(pkt, addr)
            if self.mode == "lockstep" and isinstance(pkt, S.Command) and self._cmd_this_cycle is not None:
                self._cycle()
                if self._streaming:
                    self._send_status()
        if self.netft is not None:
            self.netft.poll()

    def serve(self, max_sessions: int | None = None, max_duration_s: float | None = None) -> dict:
        t_end = None if max_duration_s is None else time.monotonic() + max_duration_s
        c = self.controller
        log.info("emulator_listening", protocol="stream-motion", host=self.address[0], port=self.address[1], mode=self.mode,
                 cycle_s=c.cfg.cycle_s, physics_step_s=c.physics_step_s, version=self.cfg.version)
        rate = Rate(c.cfg.cycle_s, spin_s=0.0)
        rate.start()
        try:
            with stop_signals(self.request_stop):
                self._loop(rate, max_sessions, t_end)
        finally:
            self.sock.close()
            if self.netft is not None:
                self.netft.close()
        summary = {"protocol": "stream-motion", "controller": c.counters.as_dict(), "rx": dict(self.rx), "tx_status": self.tx_status,
                   "sessions_done": self.sessions_done, "alarms": self.alarms, "peak_ratio": dict(self.check.peak)}
        if self.netft is not None:
            summary["netft"] = dict(self.netft.rx)
        log.info("emulator_exit", **summary)
        return summary

    def _loop(self, rate: Rate, max_sessions, t_end) -> None:
        """Lockstep: a cycle per command; realtime: a status every cycle, the commands that came by its end."""
        c = self.controller
        while not self._stop and not (max_sessions is not None and self.sessions_done >= max_sessions and not self._streaming) \
                and not (t_end is not None and time.monotonic() >= t_end):
            if self.mode == "lockstep":
                r, _, _ = select.select(self._socks(), [], [], 0.1)
                if r:
                    self._drain()
                elif self._streaming and self._last_seen and time.monotonic() - (self._last_at or 0) > self.cfg.after_last_s:
                    self._end("no stop packet after the last command")
                elif self._streaming and not self._last_seen and time.monotonic() - self._idle_since() > c.cfg.lockstep_timeout_s:
                    for _ in range(c.cfg.watchdog_cycles + int(1.0 / c.cfg.cycle_s)):
                        self._cycle()
                        if c.bits.stopped and not c.physics.qdot.any():
                            break
                    self._send_status()
                    self._end("lockstep timeout")
                continue
            if self._streaming:
                self._send_status()
            deadline = rate.next_deadline_ns
            while True:
                self._drain()
                remaining = (deadline - time.perf_counter_ns()) * 1e-9
                if remaining <= 0:
                    break
                select.select(self._socks(), [], [], remaining)
            rate.wait()
            if self._streaming and self._status_sent:  # a stream's first status is sequence 1: no cycle before it
                self._cycle()
            elif self.netft is not None:
                c.sense()  # the sensor streams while no arm session runs, too
                self.netft.publish()

    def _socks(self):
        return [self.sock] if self.netft is None else [self.sock, self.netft.sock]

    def _idle_since(self) -> float:
        """When the last command came (lockstep: no command for lockstep_timeout_s is a silent client)."""
        if self.rx["command"] != self._idle_n:
            self._idle_t, self._idle_n = time.monotonic(), self.rx["command"]
        return self._idle_t


def serve_stream_motion(controller: EmulatedController, cfg, netft=None, viewer: bool = False) -> StreamMotionServer:
    """The J519 side of `gac emulator --protocol stream-motion` (robots/registry.py names it); ``cfg``: the process's
    EmulatorProcessConfig (its ft: status puts the wrench in the v4 status)."""
    from dataclasses import replace

    sm = replace(cfg.stream_motion, ft_in_status=cfg.stream_motion.ft_in_status or cfg.ft == "status")
    return StreamMotionServer(controller, cfg.server.host, cfg.server.port, cfg.server.mode, sm, netft)

