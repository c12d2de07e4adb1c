"""A Stream Motion session over an injected transport (FANUC's ``fanuc_client`` over ``StreamMotionInterface``).

The pre-flight: stop packet -> get capability (cycle, version; adopt the controller's) -> the velocity,
acceleration and jerk tables of every axis -> (set capability) -> start; then one command per status.
``UdpTransport`` is the real one: a UDP socket connected to the controller, so that only its replies arrive.
"""

from __future__ import annotations

import errno
import select
import socket
import time
from collections import Counter
from typing import Protocol

import numpy as np

from gac_runtime.common.errors import ConfigError, RobotError
from gac_runtime.common.log import get_logger
from gac_runtime.transport import stream_motion as S
from gac_runtime.transport.udp import ArrivalClock, wait_readable

log = get_logger(__name__)


class Transport(Protocol):
    def send(self, data: bytes) -> None: ...

    def recv(self, timeout_s: float) -> bytes | None:
        """One datagram, waiting at most timeout_s (0: only if one is waiting)."""

    def waiting(self) -> bool:
        """A datagram is waiting to be read (a rehearsal asks before its call and its send path; optional: without
        it, False)."""

    def arrival_ns(self) -> int:
        """When the last datagram read reached this host (perf_counter_ns), 0 if unknown (optional: without it, 0)."""

    def close(self) -> None: ...


class UdpTransport:
    def __init__(self, host: str, port: int):
        try:
            addr = (socket.gethostbyname(host), port)
        except OSError:
            raise ConfigError("link.stream_motion.robot_host", "", f"unknown host {host!r}: expected an IP address or a "
                                                                   "resolvable name") from None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect(addr)
        self.sock.setblocking(False)
        self._socks = [self.sock]
        self._arrival = ArrivalClock(self.sock)  # the kernel's receive stamps
        self.address = addr
        self._buf = bytearray(S.MAX_PACKET + 64)
        self.errors = Counter()

    def send(self, data: bytes) -> None:
        try:
            self.sock.send(data)
        except OSError as e:  # e.g. ECONNREFUSED from an earlier ICMP port unreachable
            self.errors[f"send_error_{e.errno}"] += 1

    def waiting(self) -> bool:
        return bool(wait_readable(self._socks, 0.0))

    def arrival_ns(self) -> int:
        return self._arrival.ask()

    def recv(self, timeout_s: float) -> bytes | None:
        end = time.monotonic() + max(0.0, timeout_s)
        while True:
            try:
                n = self.sock.recv_into(self._buf)
                return bytes(self._buf[:n])
            except (BlockingIOError, InterruptedError):
                pass
            except OSError as e:
                self.errors[f"socket_error_{e.errno}"] += 1
            remaining = end - time.monotonic()
            if remaining <= 0:
                return None
            select.select([self.sock], [], [], remaining)

    def close(self) -> None:
        self.sock.close()


class StreamMotionSession:
    """The protocol's steps, each a method; what the controller said is kept (capability, tables, counters)."""

    def __init__(self, transport: Transport, version: int = 3, timeout_s: float = 5.0):
        self.t = transport
        self.version = version
        self.timeout_s = timeout_s
        self.capability: S.Capability | None = None
        self.tables: dict[S.ThresholdKind, S.ThresholdReply] = {}
        self.rx = Counter()
        self._cmd = S.command_buffer()
        self._scratch_cmd = S.command_buffer()  # a rehearsal packs here (rehearse_command)
        self._last_status: bytes | None = None  # the newest status datagram (a rehearsal decodes it again)
        self.newest_read_last = False  # newest_status's answer was the last datagram it read (its arrival is the socket's)
        self._seq_seen: int | None = None  # the stream's newest status sequence number (None: no status since START)

    RETRY_S = 0.25  # a request whose reply is lost (or late) on the way is sent again this often

    def _request(self, request: bytes, kind: type, what: str, match=lambda p: True):
        """Send an idempotent request (capability, threshold) and await its reply, re-sending it every RETRY_S."""
        end = time.monotonic() + self.timeout_s
        self.t.send(request)
        resend = time.monotonic() + self.RETRY_S
        while (remaining := end - time.monotonic()) > 0:
            data = self.t.recv(min(remaining, max(0.0, resend - time.monotonic())))
            if data is None:
                if time.monotonic() >= resend:
                    self.rx["request_resent"] += 1
                    self.t.send(request)
                    resend = time.monotonic() + self.RETRY_S
                continue
            pkt = S.try_decode_from_robot(data)
            if isinstance(pkt, kind) and match(pkt):
                return pkt
            self.rx["unexpected_" + (type(pkt).__name__)] += 1
        errors = getattr(self.t, "errors", {})
        if any(k.endswith(f"_{errno.ECONNREFUSED}") for k in errors):  # the kernel's ICMP port unreachable
            raise RobotError(f"no {what} from the controller within {self.timeout_s:g} s: nothing listens on that port "
                             "(is the emulator running, and on this port?)")
        raise RobotError(f"no {what} from the controller within {self.timeout_s:g} s (is it reachable, and J519 running? a "
                         "gac emulator answers only its own protocol: --link gac)")

    def stop(self) -> None:
        self.t.send(S.encode_stop(self.version))

    def get_capability(self) -> S.Capability:
        cap = self._request(S.encode_capability(S.Capability(False, self.version)), S.Capability, "capability reply",
                            lambda c: not c.set)
        self.capability = cap
        self.version = cap.available_version  # every later packet speaks the controller's version
        return cap

    def set_capability(self, start_move: int, use_tcp: int = 0) -> S.Capability:
        return self._request(S.encode_capability(S.Capability(True, self.version, 1, 0, start_move, 0, use_tcp)),
                             S.Capability, "set-capability reply", lambda c: c.set)

    def thresholds(self, axes: int) -> dict[S.ThresholdKind, np.ndarray]:
        """The (axes x 2 x 20) tables of each kind: [:, 0] no payload, [:, 1] full payload (FANUC units, deg)."""
        out = {}
        for kind in S.ThresholdKind:
            tab = np.zeros((axes, 2, 20))
            for axis in range(1, axes + 1):
                r = self._request(S.encode_threshold_request(self.version, axis, kind), S.ThresholdReply,
                                  f"{kind.name.lower()} threshold of axis {axis}",
                                lambda p, a=axis, k=kind: p.axis == a and p.kind == k)
                tab[axis - 1, 0], tab[axis - 1, 1] = r.no_payload, r.full_payload
            out[kind] = tab
        return out

    def start(self) -> None:
        self.t.send(S.encode_start(self.version))
        self._seq_seen = None  # a stream counts its statuses from 1

    def _note_seq(self, seq: int) -> None:
        """A stream's statuses count from 1, +1 a cycle: a start elsewhere or a skip is counted and logged once per
        stream, as FANUC's client logs them (``Status seq skipped``)."""
        last = self._seq_seen
        if last is None:
            if seq != 1:
                self.rx["status_seq_start_elsewhere"] += 1
                log.warning("stream_motion_status_seq", expected=1, received=seq, what="the stream's first status")
        else:
            d = (seq - last) & 0xFFFFFFFF
            if d == 0 or d >= 1 << 31:
                return  # a duplicate or an older status: counted where it is dropped
            if d > 1:
                if not self.rx["status_seq_skipped"]:
                    log.warning("stream_motion_status_seq", expected=(last + 1) & 0xFFFFFFFF, received=seq, what="skipped")
                self.rx["status_seq_skipped"] += d - 1
        self._seq_seen = seq

    def newest_status(self, timeout_s: float) -> S.StatusPacket | None:
        """Drain; the newest status (waiting up to timeout_s for one when none is in)."""
        newest = None
        data = self.t.recv(timeout_s)
        while data is not None:
            self.newest_read_last = False  # (True again below if this datagram is the newest status)
            pkt = S.try_decode_from_robot(data)
            if isinstance(pkt, S.StatusPacket):
                self.rx["status"] += 1
                self._last_status = data
                self._note_seq(pkt.seq)
                if newest is None:
                    newest, self.newest_read_last = pkt, True
                elif 0 < (pkt.seq - newest.seq) & 0xFFFFFFFF < 1 << 31:  # later in sequence (arrival order may differ)
                    self.rx["status_dropped_for_newer"] += 1
                    newest, self.newest_read_last = pkt, True
                else:
                    self.rx["status_dropped_older"] += 1
            elif isinstance(pkt, S.ProtocolError):
                self.rx[type(pkt).__name__] += 1
            else:
                self.rx["unexpected_" + type(pkt).__name__] += 1
            data = self.t.recv(0.0)
        return newest

    def rehearse_command(self, seq: int, joint_deg) -> None:
        """``command``'s packing into a scratch buffer, nothing sent, and the last status decoded again, nothing counted
        (a rehearsal, loop.rehearse_s)."""
        S.pack_command_into(self._scratch_cmd, self.version, seq, joint_deg, False, True)
        if self._last_status is not None:
            S.try_decode_from_robot(self._last_status)

    def command(self, seq: int, joint_deg, last: bool = False, motion: bool = True) -> None:
        S.pack_command_into(self._cmd, self.version, seq, joint_deg, last, motion)
        self.t.send(self._cmd)
