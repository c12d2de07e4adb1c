"""UDP client of the robot: START, then newest-status reads and command sends, then last command + STOP.

An arm whose statuses say TORQUE_DRIVEN (protocol v3) takes TORQUE_COMMANDs: the link offers torque, not velocity."""

from __future__ import annotations

import socket
import time
from collections import Counter

import numpy as np

from gac_runtime.common.errors import ConfigError
from gac_runtime.common.log import get_logger
from gac_runtime.robots.base import Robot, RobotError, RobotState
from gac_runtime.robots.gac.config import GacRobotConfig
from gac_runtime.transport import protocol as P
from gac_runtime.transport import stream_motion as S
from gac_runtime.transport.udp import ArrivalClock, drain, open_udp, wait_readable

log = get_logger(__name__)
_TORQUE_DRIVEN = int(P.StatusBits.TORQUE_DRIVEN)
_COMMAND, _TORQUE_COMMAND, _LAST = int(P.PacketType.COMMAND), int(P.PacketType.TORQUE_COMMAND), int(P.CommandFlags.LAST)


def probe_silent_peer(addr: tuple[str, int], timeout_s: float = 0.3) -> str | None:
    """Why a robot address answered no START: nothing listens there (the kernel's port-unreachable), or a FANUC Stream
    Motion controller does (it answers a J519 capability request, which moves nothing). None: neither could be told."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.connect(addr)  # connected: an ICMP port-unreachable comes back as ECONNREFUSED
        sock.settimeout(timeout_s)
        sock.send(S.encode_capability(S.Capability(False, 3)))
        data = sock.recv(S.MAX_PACKET)
    except ConnectionRefusedError:
        return "nothing listens on that port (is the emulator running, and on this port?)"
    except OSError:
        return None
    finally:
        sock.close()
    if isinstance(S.try_decode_from_robot(data), S.Capability):
        return ("it speaks FANUC Stream Motion (J519), not the gac protocol: use --link stream-motion "
                "(link.kind: stream-motion)")
    return None


class GacRobot(Robot):
    """Talks to an emulator (``gac emulator``) or a controller relay that speaks docs/protocol.md."""

    def __init__(self, qdot_max=None, cfg: GacRobotConfig = GacRobotConfig(), *, limits=None, dt=None, torque_drive=None):
        super().__init__(qdot_max, limits, dt)
        self.cfg = cfg
        self._drive = torque_drive  # the arm's TorqueDrive (its description's), for a torque-driven arm's limits
        try:
            self.robot_addr = (socket.gethostbyname(cfg.robot_host), cfg.robot_port)
        except OSError:
            raise ConfigError("link.gac.robot_host", "", f"unknown host {cfg.robot_host!r}: expected an IP address or a "
                                                         "resolvable name") from None
        self.sock: socket.socket | None = None
        self._arrival: ArrivalClock | None = None
        self._sock_list: list[socket.socket] = []
        self._status_read_last = False
        self._sink: socket.socket | None = None  # where a rehearsal's scratch command goes (cfg.rehearse_sendto)
        self._sink_addr: tuple[str, int] | None = None
        self._buf = bytearray(P.MAX_PACKET + 64)
        self._packer = P.CommandPacker()
        self._reader = P.StatusReader()
        self._scratch_packer = P.CommandPacker()  # a rehearsal packs here (rehearse_send)
        self._sink_buf = bytearray(P.MAX_PACKET + 64)
        self._last_status: bytes | None = None  # the newest status's datagram (a rehearsal decodes it again)
        self._last_seq = -1
        self.rx = Counter()  # datagrams by outcome: status, stale_status, foreign, <ErrorClass>
        self.tx_commands = 0
        self.starts_refused_busy = 0  # STARTs the robot answered BUSY (another client's session), retried
        self._torque_driven = False  # the newest status's TORQUE_DRIVEN bit
        self._spin_ns = int(cfg.spin_s * 1e9)

    @property
    def is_connected(self) -> bool:
        return self.sock is not None

    @property
    def local_address(self) -> tuple[str, int]:
        if self.sock is None:
            raise RobotError("not connected")
        return self.sock.getsockname()

    def connect(self, timeout_s: float | None = None) -> RobotState:
        timeout_s = self.cfg.connect_timeout_s if timeout_s is None else timeout_s
        try:
            sock = open_udp(self.cfg.local_host, self.cfg.local_port, rcvbuf=1 << 16)
        except OSError as e:
            raise RobotError(f"cannot bind {self.cfg.local_host}:{self.cfg.local_port}: {e.strerror}") from None
        self.sock = sock
        self._sock_list = [sock]
        self._arrival = ArrivalClock(sock)
        self._status_read_last = False  # the newest status was the last datagram read (its arrival is the socket's)
        if self.cfg.rehearse_sendto:
            self._open_sink(sock.getsockname()[0])
        self._last_seq = -1
        self._busy = False
        self._start_stream()
        deadline = time.monotonic() + timeout_s
        start = P.encode_start()
        busy = False
        while time.monotonic() < deadline:
            sock.sendto(start, self.robot_addr)
            state = self._read_state(min(self.cfg.start_retry_s, max(0.0, deadline - time.monotonic())))
            if self._busy:  # another client holds the session: it is its until it stops or expires; ask again
                if not busy:
                    log.warning("udp_robot_busy", robot=f"{self.robot_addr[0]}:{self.robot_addr[1]}",
                                action=f"retrying START for up to {timeout_s:g} s")
                busy, self._busy = True, False
                self.starts_refused_busy += 1
                time.sleep(min(self.cfg.start_retry_s, max(0.0, deadline - time.monotonic())))
                continue
            if state is not None:
                self._adopt_actuation()
                log.info("udp_robot_connected", robot=f"{self.robot_addr[0]}:{self.robot_addr[1]}", local=sock.getsockname()[1], seq=state.seq)
                return self._deliver(state)
        self.disconnect()
        other = None if busy else probe_silent_peer(self.robot_addr)
        if other:
            raise RobotError(f"no status from the robot at {self.robot_addr[0]}:{self.robot_addr[1]} within {timeout_s:g} s: "
                             f"{other}")
        if busy:
            raise RobotError(f"the robot at {self.robot_addr[0]}:{self.robot_addr[1]} stayed busy for {timeout_s:g} s: "
                             "another client holds its session (BUSY); stop that client, or wait for its session to expire")
        raise RobotError(
            f"no status from the robot at {self.robot_addr[0]}:{self.robot_addr[1]} within {timeout_s:g} s "
            "(is the emulator running?)"
        )

    def _adopt_actuation(self) -> None:
        """What the arm takes, from its first status: joint torques (TORQUE_DRIVEN) or joint velocities."""
        if self._torque_driven:
            from gac_runtime.core.limits import TorqueLimiter

            d = self._drive
            if d is None:
                from gac_runtime.model.lrmate200id7l import LRMATE200ID7L

                d = LRMATE200ID7L.torque
            self.actuations, self.mode = ("torque",), "torque"
            self.torque_limiter = TorqueLimiter(self.cfg.tau_max or d.tau_max, self.cfg.tau_rate_max or d.tau_rate_max,
                                                self.dt or 0.002)
        else:
            self.actuations, self.mode = ("velocity",), "velocity"

    def _read_state(self, timeout_s: float = 0.0, due_ns: int | None = None, spin_s: float = 0.0003) -> RobotState | None:
        """Drain the socket; return the newest status not seen before (None if none within timeout_s).

        Waiting: block in select() (a packet wakes it at once) until spin_s before ``due_ns``, then spin
        on non-blocking reads, as ur_rtde's waitPeriod does against its own clock. With no due time (a lockstep
        robot), spin first for the link's ``spin_s`` (0: not at all), then block.
        """
        if self.sock is None:
            raise RobotError("read_state: not connected")
        newest = self._drain()
        if newest is not None or timeout_s <= 0.0:
            return newest
        clock = time.perf_counter_ns if self.rehearsal is None else self.rehearsal.clock  # (a test's, injected)
        now = clock()
        end = now + int(timeout_s * 1e9)
        spin_from = end if due_ns is None else min(end, due_ns - int(spin_s * 1e9))
        rehearse_at = self._rehearsal_at(due_ns) or end
        poll_until = now + self._spin_ns if due_ns is None else 0
        while newest is None:
            now = clock()
            if now >= end:
                break
            if now >= rehearse_at:
                nxt = self._run_rehearsal(now)
                if nxt is None and self._rehearsing():  # once: and again through the spin before the status
                    nxt = max(spin_from, now)  # (spinning anyway, the core may as well keep warm)
                rehearse_at = end if nxt is None else nxt
                newest = self._drain()  # in before the rehearsal ended: answered now
                continue
            if poll_until <= now < spin_from:
                self._wait_readable((min(spin_from, rehearse_at) - now) * 1e-9)
            newest = self._drain()
        if newest is None:  # woke past the end (e.g. this process was descheduled): look once more
            newest = self._drain()
        return newest

    def _wait_readable(self, timeout_s: float) -> None:
        """Sleep until a datagram is in or ``timeout_s`` is up (a test on an injected clock replaces this)."""
        wait_readable([self.sock], timeout_s)

    def _open_sink(self, host: str) -> None:
        """The socket a rehearsal's scratch command is sent to: this process's own, on the link's address."""
        try:
            self._sink = open_udp("127.0.0.1" if host == "0.0.0.0" else host, 0, rcvbuf=1 << 12)
        except OSError as e:
            log.warning("udp_robot_rehearse_sendto_off", reason=e.strerror)
            return
        self._sink_addr = self._sink.getsockname()

    def _rehearse_wire(self, qdot: np.ndarray) -> None:
        packet = self._scratch_packer.pack(0, qdot, 0, _COMMAND)
        if self._sink_addr is not None:  # the send path too, to this link's own sink (never the robot), and read back
            try:
                self.sock.sendto(packet, self._sink_addr)
                self._sink.recv_into(self._sink_buf)
            except OSError as e:  # BlockingIOError: dropped on the way; anything else: this warm-up is not for here
                if not isinstance(e, BlockingIOError):
                    self._close_sink()
                    log.warning("udp_robot_rehearse_sendto_off", reason=e.strerror or str(e))
        if self._last_status is not None:  # and the receive side: the newest status read again, nothing counted
            self._reader.read(self._last_status, 0)

    def _drain(self) -> RobotState | None:
        newest: RobotState | None = None
        read = self._reader.read
        for data, addr in drain(self.sock, self._buf, self.rx):
            self._status_read_last = False
            if addr != self.robot_addr:  # not from the robot: counted by what it was, never used
                self.rx["foreign"] += 1
                self.rx[f"foreign_{type(P.try_decode(data)).__name__}"] += 1
                continue
            st = read(data, 0)  # a well-formed v2/v3 status in one pass; anything else decoded (and named) below
            if st is None:
                pkt = P.try_decode(data)
                if isinstance(pkt, P.ProtocolError):
                    self.rx[type(pkt).__name__] += 1
                    if self.rx[type(pkt).__name__] <= 3:
                        log.warning("udp_robot_bad_packet", error=str(pkt), bytes=len(data))
                    continue
                if isinstance(pkt, P.Busy):
                    self.rx["busy"] += 1
                    self._busy = True
                    continue
                if not isinstance(pkt, P.Status):
                    self.rx[f"unexpected_{type(pkt).__name__}"] += 1
                    continue
                st = P.robot_state(pkt, 0)  # a version 1 status (the reader takes 2 and 3)
            if st.seq <= self._last_seq and self._last_seq - st.seq < (1 << 31):
                self.rx["stale_status"] += 1
                continue
            if self._last_seq >= 0 and st.seq - self._last_seq > self.cfg.max_seq_jump:
                # one corrupted sequence number is a fault of one packet, not of the session (a restarted robot
                # starts again from 0, a new session: its statuses are stale here, and the link ends as stale)
                self.rx["implausible_seq"] += 1
                continue
            if newest is not None:
                self.rx["status_dropped_for_newer"] += 1
            newest, self._last_status = st, data
            self._torque_driven = bool(st.status.code & _TORQUE_DRIVEN)
            st.received_ns = time.perf_counter_ns()
            self._last_seq = st.seq
            self._status_read_last = True
            self.rx["status"] += 1
        return newest

    def _send(self, seq: int, qdot: np.ndarray, last: bool, ptype: int = _COMMAND) -> None:
        packet = self._packer.pack(seq, qdot, _LAST if last else 0, ptype)
        try:
            self.sock.sendto(packet, self.robot_addr)
            self.tx_commands += 1
        except OSError as e:
            self.rx[f"send_error_{e.errno}"] += 1

    def _send_torque(self, seq: int, tau: np.ndarray, last: bool) -> None:
        self._send(seq, tau, last, _TORQUE_COMMAND)

    def _finish(self) -> None:
        if self.sock is None:
            return
        seq = max(self._last_seq, 0)
        try:
            if self.mode == "torque":  # the last torque, flagged last: the arm's brake takes it (none sent: it holds)
                if self._last_sent is not self._zero:
                    self._send_torque(seq, np.asarray(self._last_sent, dtype=float), True)
            else:
                self._send(seq, np.zeros(self.qdot_max.shape), True)
            self.sock.sendto(P.encode_stop(), self.robot_addr)
        except OSError:
            pass
        log.info("udp_robot_stop_sent", seq=seq)

    def status_waiting(self) -> bool:
        return self.sock is not None and bool(wait_readable(self._sock_list, 0.0))

    def status_arrival_ns(self) -> int:
        if self.sock is None or not self._status_read_last:  # something read after it: its stamp is that one's
            return 0
        return self._arrival.ask()

    def _close_sink(self) -> None:
        if self._sink is not None:
            self._sink.close()
        self._sink = self._sink_addr = None

    def disconnect(self) -> None:
        self._close_sink()
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def counters(self) -> dict[str, int]:
        return {**dict(self.rx), "tx_commands": self.tx_commands, "starts_refused_busy": self.starts_refused_busy,
                **super().counters()}


def build(ctx) -> GacRobot:
    """The gac link for the registry (robots/registry.py)."""
    from gac_runtime.model.registry import get_robot

    desc = get_robot(ctx.robot.model)
    return GacRobot(cfg=ctx.settings, limits=desc.joint_limits(ctx.joint_speed_scale), dt=ctx.period_s,
                    torque_drive=desc.torque)
