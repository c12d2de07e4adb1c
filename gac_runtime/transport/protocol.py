"""Codec of the project's joint-velocity robot protocol ("gac", modeled on Stream Motion / J519). See docs/protocol.md.

UDP, big-endian, fixed-size packets; every packet starts with ``type`` (u32) and ``version`` (u32). Since version 2
every packet ends in a CRC-32 (zlib) of all its other bytes: a corrupted datagram is detected, counted and treated
as a missed cycle. Version 3 (this one's) adds TORQUE_COMMAND and the status bit TORQUE_DRIVEN: a torque-driven arm
takes joint torques instead of velocities. Version 1 and 2 packets are still read and answered.

  START    client -> robot   8 B (+4)  begin streaming status to the sender's address
  STATUS   robot  -> client 180 B (+4) every cycle: seq, robot time, status bits, error, q, qdot, F/T, counters
  COMMAND  client -> robot  64 B (+4)  seq of the status it answers, flags (bit 0: last command), qdot
  TORQUE_COMMAND  c -> r    64 B (+4)  v3: the same for a torque-driven arm, joint torques in N m (gravity included)
  STOP     client -> robot   8 B (+4)  end the session; the robot holds still
  BUSY     robot  -> client  12 B      v2: the START was refused, another client holds the session

The one codec is used by both ends. ``decode`` never raises anything but ``ProtocolError`` subclasses,
whatever bytes it is given; ``try_decode`` returns the error instead of raising.
"""

from __future__ import annotations

import enum
import math
import struct
import zlib
from dataclasses import dataclass

import numpy as np

from gac_runtime.common.errors import ProtocolError
from gac_runtime.model.state import RobotState, RobotStatus, StopCause, WrenchSource
from gac_runtime.transport.datagram import (ChecksumError, FieldValueError, NonFiniteValueError,  # noqa: F401 (shared)
                                            PacketLengthError, UnknownPacketTypeError, VersionMismatchError, length)
from gac_runtime.transport.datagram import try_decode as _try_decode

VERSION = 3
VERSIONS = (1, 2, 3)
DOF = 6


class PacketType(enum.IntEnum):
    START = 0
    STATUS = 1
    COMMAND = 2
    STOP = 3
    BUSY = 4  # v2
    TORQUE_COMMAND = 5  # v3


class StatusBits(enum.IntFlag):
    """Status bits of the STATUS packet."""

    READY = 1 << 0  # streaming, commands accepted
    IN_MOTION = 1 << 1  # some joint moves faster than 1e-3 rad/s
    WATCHDOG_STOP = 1 << 2  # no valid command for the watchdog's cycles: decelerated to standstill
    PROTECTIVE_STOP = 1 << 3  # contact force over the limit
    ERROR = 1 << 4  # stopped with an error (see error code), e.g. a joint limit
    COMMAND_RECEIVED = 1 << 5  # a valid command answered the previous status
    TORQUE_DRIVEN = 1 << 6  # v3: the arm takes TORQUE_COMMAND (joint torques), not COMMAND

    @property
    def stopped(self) -> bool:
        return (int(self) & _STOPPED) != 0  # int arithmetic: Flag operators build a member per call

    def with_bit(self, bit: StatusBits, on: bool) -> StatusBits:
        """These bits with ``bit`` set or cleared (one cached lookup, no Flag arithmetic)."""
        return _status_bits((int(self) | int(bit)) if on else (int(self) & ~int(bit)))


_STOPPED = int(StatusBits.WATCHDOG_STOP | StatusBits.PROTECTIVE_STOP | StatusBits.ERROR)
_BITS: dict[int, StatusBits] = {}


def _status_bits(v: int) -> StatusBits:
    """The StatusBits member for ``v``, built once (StatusBits(v) builds one per call; 0 is a falsy member)."""
    b = _BITS.get(v)
    if b is None:
        b = _BITS[v] = StatusBits(v)
    return b


class ErrorCode(enum.IntEnum):
    NONE = 0
    JOINT_LIMIT = 1
    FORCE_LIMIT = 2
    WATCHDOG = 3
    COMMAND_LIMIT = 4  # v2: a command implied an acceleration beyond the robot's limits: refused, the robot stopped


class CommandFlags(enum.IntFlag):
    LAST = 1 << 0  # last command of the stream: the robot stops after applying it


# ----------------------------------------------------------------------------- errors


# the datagram errors are transport/datagram.py's, shared by every codec (imported above)


# ----------------------------------------------------------------------------- layouts

_HEADER = struct.Struct(">II")  # type, version
_START = _HEADER
_STOP = _HEADER
# type, version, seq, time_us, status bits, error code, cmd_missed, cmd_stale, q[6], qdot[6], wrench[6]
_STATUS = struct.Struct(">IIIQIIII6d6d6d")
# type, version, seq (answered), flags, qdot[6]
_COMMAND = struct.Struct(">IIII6d")

_ALL_BITS = int(sum(StatusBits))
_V2_BITS = _ALL_BITS & ~int(StatusBits.TORQUE_DRIVEN)

_CRC = struct.Struct(">I")

SIZES = {  # version 1 sizes; a version 2 packet adds the 4 B CRC
    PacketType.START: _START.size,
    PacketType.STATUS: _STATUS.size,
    PacketType.COMMAND: _COMMAND.size,
    PacketType.STOP: _STOP.size,
    PacketType.BUSY: _HEADER.size,
    PacketType.TORQUE_COMMAND: _COMMAND.size,  # the COMMAND layout, torques in the qdot fields
}
MAX_PACKET = max(SIZES.values()) + _CRC.size


def size(ptype: PacketType, version: int = VERSION) -> int:
    return SIZES[ptype] + (_CRC.size if version >= 2 else 0)


def _seal(body: bytes, version: int) -> bytes:
    return body + _CRC.pack(zlib.crc32(body)) if version >= 2 else body


@dataclass(frozen=True, slots=True)
class Start:
    version: int = VERSION


@dataclass(frozen=True, slots=True)
class Stop:
    version: int = VERSION


@dataclass(frozen=True, slots=True)
class Busy:
    version: int = VERSION


@dataclass(frozen=True, slots=True)
class Status:
    seq: int
    time_us: int  # robot clock, microseconds since the session started
    bits: StatusBits
    error: ErrorCode
    cmd_missed: int  # cycles of this session with no command answering their status
    cmd_stale: int  # commands that answered an older status than the latest
    q: tuple[float, ...]  # rad
    qdot: tuple[float, ...]  # rad/s
    wrench: tuple[float, ...]  # raw F/T reading [N x3, N m x3]: load of the tool on the sensor, sensor frame
    version: int = VERSION


@dataclass(frozen=True, slots=True)
class Command:
    seq: int  # sequence number of the status this answers
    flags: CommandFlags
    qdot: tuple[float, ...]  # rad/s
    version: int = VERSION


@dataclass(frozen=True, slots=True)
class TorqueCommand:
    """Joint torques answering a status, for a torque-driven arm (v3 TORQUE_COMMAND)."""

    seq: int
    flags: CommandFlags
    tau: tuple[float, ...]  # N m, gravity included
    version: int = VERSION


Packet = Start | Stop | Busy | Status | Command | TorqueCommand


# ----------------------------------------------------------------------------- encode


def encode_start(version: int = VERSION) -> bytes:
    return _seal(_START.pack(PacketType.START, version), version)


def encode_stop(version: int = VERSION) -> bytes:
    return _seal(_STOP.pack(PacketType.STOP, version), version)


def encode_busy(version: int = VERSION) -> bytes:
    return _seal(_HEADER.pack(PacketType.BUSY, version), version)


def _u32(name: str, v: int, ptype: str) -> int:
    if not (0 <= int(v) <= 0xFFFFFFFF):
        raise FieldValueError(f"{ptype}.{name}: {v} does not fit in u32")
    return int(v)


def encode_status(s: Status) -> bytes:
    for name in ("q", "qdot", "wrench"):
        vals = getattr(s, name)
        if len(vals) != DOF:
            raise FieldValueError(f"STATUS.{name}: expected {DOF} values, got {len(vals)}")
        if not all(map(math.isfinite, vals)):
            raise NonFiniteValueError(f"STATUS.{name}: non-finite value in {list(vals)}")
    return _seal(_STATUS.pack(
        PacketType.STATUS,
        s.version,
        _u32("seq", s.seq, "STATUS"),
        int(s.time_us) & 0xFFFFFFFFFFFFFFFF,
        int(s.bits) if s.version >= 3 else int(s.bits) & _V2_BITS,
        int(s.error) if s.version >= 2 or s.error is not ErrorCode.COMMAND_LIMIT else int(ErrorCode.NONE),
        _u32("cmd_missed", s.cmd_missed, "STATUS"),
        _u32("cmd_stale", s.cmd_stale, "STATUS"),
        *s.q,
        *s.qdot,
        *s.wrench,
    ), s.version)


def command_buffer(version: int = VERSION) -> bytearray:
    """A reusable buffer for ``pack_command_into`` (the hot path sends without allocating)."""
    return bytearray(size(PacketType.COMMAND, version))


def pack_command_into(buf: bytearray, seq: int, qdot, flags: int = 0, version: int = VERSION,
                      ptype: PacketType = PacketType.COMMAND) -> None:
    """COMMAND (or, v3, TORQUE_COMMAND with torques) into ``buf`` (sized by ``command_buffer``); the values must already
    be finite and limited (the link's job)."""
    _COMMAND.pack_into(buf, 0, ptype, version, seq & 0xFFFFFFFF, flags, *qdot)
    if version >= 2:
        _CRC.pack_into(buf, _COMMAND.size, zlib.crc32(memoryview(buf)[: _COMMAND.size]))


_COMMAND_HEAD = struct.Struct(">IIII")  # ptype, version, seq, flags: the head of COMMAND / TORQUE_COMMAND


class CommandPacker:
    """``pack_command_into`` for one reusable buffer, cheaper per packet (the link's hot path): the values go in
    through a big-endian view of the buffer, the header and CRC by ``struct``; the same bytes (tests/test_protocol.py)."""

    def __init__(self, version: int = VERSION):
        self.version = version
        self.buf = command_buffer(version)
        self._values = np.frombuffer(self.buf, dtype=">f8", count=DOF, offset=_COMMAND_HEAD.size)
        self._body = memoryview(self.buf)[: _COMMAND.size]

    def pack(self, seq: int, qdot, flags: int = 0, ptype: int = PacketType.COMMAND) -> bytearray:
        """The packet for ``seq`` with joint velocities (or, TORQUE_COMMAND, torques) ``qdot``, in ``buf``; the values
        must already be finite and limited (the link's job)."""
        self._values[:] = qdot
        _COMMAND_HEAD.pack_into(self.buf, 0, ptype, self.version, seq & 0xFFFFFFFF, flags)
        if self.version >= 2:
            _CRC.pack_into(self.buf, _COMMAND.size, zlib.crc32(self._body))
        return self.buf


def encode_command(seq: int, qdot, flags: CommandFlags = CommandFlags(0), version: int = VERSION,
                   ptype: PacketType = PacketType.COMMAND) -> bytes:
    name, field = ("TORQUE_COMMAND", "tau") if ptype is PacketType.TORQUE_COMMAND else ("COMMAND", "qdot")
    if ptype is PacketType.TORQUE_COMMAND and version < 3:
        raise VersionMismatchError(f"TORQUE_COMMAND: needs protocol version 3, got {version}")
    vals = [float(v) for v in qdot]
    if len(vals) != DOF:
        raise FieldValueError(f"{name}.{field}: expected {DOF} values, got {len(vals)}")
    if not all(map(math.isfinite, vals)):
        raise NonFiniteValueError(f"{name}.{field}: non-finite value in {vals}")
    return _seal(_COMMAND.pack(ptype, version, _u32("seq", seq, name), int(flags), *vals), version)


def encode_torque_command(seq: int, tau, flags: CommandFlags = CommandFlags(0), version: int = VERSION) -> bytes:
    return encode_command(seq, tau, flags, version, PacketType.TORQUE_COMMAND)


# ----------------------------------------------------------------------------- decode


def _check_finite(vals: tuple[float, ...], what: str) -> None:
    for v in vals:
        if not math.isfinite(v):
            raise NonFiniteValueError(f"{what}: non-finite value in {list(vals)}")


def _type_version(data, types: type[enum.IntEnum], family: str = ""):
    """(type, version, length) of a datagram: long enough for the header, of a known type."""
    n = length(data)
    if n < _HEADER.size:
        raise PacketLengthError(f"datagram of {n} B is shorter than the {_HEADER.size} B header")
    ptype_raw, version = _HEADER.unpack_from(data, 0)
    try:
        return types(ptype_raw), version, n
    except ValueError:
        raise UnknownPacketTypeError(f"unknown {family}packet type {ptype_raw} ({n} B)") from None


def decode_header(data, types: type[enum.IntEnum], sizes: dict, version: int, family: str = ""):
    """The (type, length) of a datagram after the checks every packet of these protocols shares."""
    ptype, got_version, n = _type_version(data, types, family)
    if got_version != version:
        raise VersionMismatchError(f"{ptype.name}: protocol version {got_version}, expected {version}")
    if n != sizes[ptype]:
        raise PacketLengthError(f"{ptype.name}: {n} B, expected {sizes[ptype]} B")
    return ptype, n


def decode(data: bytes) -> Packet:
    """Decode one datagram; raises a ProtocolError subclass naming the packet type and what was wrong."""
    ptype, version, n = _type_version(data, PacketType)
    if version not in VERSIONS or (ptype is PacketType.BUSY and version < 2) or \
            (ptype is PacketType.TORQUE_COMMAND and version < 3):
        raise VersionMismatchError(f"{ptype.name}: protocol version {version}, expected one of {VERSIONS}")
    want = size(ptype, version)
    if n != want:
        raise PacketLengthError(f"{ptype.name}: {n} B, expected {want} B (version {version})")
    if version >= 2:
        body = _CRC.size
        (crc,) = _CRC.unpack_from(data, n - body)
        if crc != zlib.crc32(memoryview(data)[: n - body]):
            raise ChecksumError(f"{ptype.name}: CRC-32 0x{crc:08x} does not match its bytes (corrupted)")
    if ptype is PacketType.START:
        return Start(version)
    if ptype is PacketType.STOP:
        return Stop(version)
    if ptype is PacketType.BUSY:
        return Busy(version)
    if ptype is PacketType.COMMAND or ptype is PacketType.TORQUE_COMMAND:
        name = ptype.name
        _, _, seq, flags, *qdot = _COMMAND.unpack_from(data, 0)
        qdot_t = tuple(qdot)
        _check_finite(qdot_t, f"{name}.{'qdot' if ptype is PacketType.COMMAND else 'tau'}")
        if flags & ~int(CommandFlags.LAST):
            raise FieldValueError(f"{name}.flags: unknown bits 0x{flags:08x}")
        if ptype is PacketType.TORQUE_COMMAND:
            return TorqueCommand(seq=seq, flags=CommandFlags(flags), tau=qdot_t, version=version)
        return Command(seq=seq, flags=CommandFlags(flags), qdot=qdot_t, version=version)
    # STATUS
    f = _STATUS.unpack_from(data, 0)
    seq, time_us, bits, error, missed, stale = f[2:8]
    q, qdot, wrench = tuple(f[8:14]), tuple(f[14:20]), tuple(f[20:26])
    _check_finite(q, "STATUS.q")
    _check_finite(qdot, "STATUS.qdot")
    _check_finite(wrench, "STATUS.wrench")
    if bits & ~(_ALL_BITS if version >= 3 else _V2_BITS):
        raise FieldValueError(f"STATUS.bits: unknown bits 0x{bits:08x}")
    try:
        err = ErrorCode(error)
        if version < 2 and err is ErrorCode.COMMAND_LIMIT:
            raise ValueError
    except ValueError:
        raise FieldValueError(f"STATUS.error: unknown error code {error}") from None
    return Status(seq, time_us, _status_bits(bits), err, missed, stale, q, qdot, wrench, version)


def try_decode(data: bytes) -> Packet | ProtocolError:
    """``decode`` that returns the error instead of raising it (for receive loops)."""
    return _try_decode(decode, data)


# ----------------------------------------------------------------------------- onto the neutral robot state

_STOP_CAUSE = {ErrorCode.WATCHDOG: StopCause.WATCHDOG, ErrorCode.FORCE_LIMIT: StopCause.PROTECTIVE,
               ErrorCode.JOINT_LIMIT: StopCause.JOINT_LIMIT, ErrorCode.COMMAND_LIMIT: StopCause.ERROR}


_READY, _IN_MOTION = int(StatusBits.READY), int(StatusBits.IN_MOTION)
_ERROR_NAMES = {e: e.name for e in ErrorCode}  # (an enum's .name is a property lookup each time)
_PROTECTIVE, _WATCHDOG, _ERROR = int(StatusBits.PROTECTIVE_STOP), int(StatusBits.WATCHDOG_STOP), int(StatusBits.ERROR)


def robot_status(bits: StatusBits, error: ErrorCode) -> RobotStatus:
    """This protocol's status bits and error code as a protocol-neutral ``RobotStatus``."""
    b = int(bits)  # int arithmetic: Flag operators build a member per call (the loop reads a status every tick)
    stop = StopCause.NONE
    if b & _PROTECTIVE:
        stop = StopCause.PROTECTIVE
    elif b & _WATCHDOG:
        stop = StopCause.WATCHDOG
    elif b & _ERROR:
        stop = _STOP_CAUSE.get(error, StopCause.ERROR)
    return RobotStatus(ready=bool(b & _READY), in_motion=bool(b & _IN_MOTION), stop=stop, code=b, detail=_ERROR_NAMES[error])


class StatusReader:
    """STATUS datagrams of versions 2 and 3 read straight into a ``RobotState``, for a link's receive loop: the checks
    ``decode`` makes (length, CRC-32, finite values, known bits and error code) in one pass, and ``robot_state``'s
    mapping, without the ``Status`` between (a status every tick: one pass, no object between; benchmarks/tick_full.py
    measures it). ``read`` returns None for any datagram it does not take whole (another type or version, or one that
    fails a check): decode that one with ``try_decode``, which names what is wrong. tests/test_protocol.py holds the
    two to the same states and the same refusals."""

    _HEAD = {struct.pack(">II", PacketType.STATUS, v): _ALL_BITS if v >= 3 else _V2_BITS for v in (2, 3)}  # -> bits
    _N = _STATUS.size + _CRC.size
    _ERRORS = {int(e): e for e in ErrorCode}

    def read(self, data: bytes, received_ns: int) -> RobotState | None:
        if len(data) != self._N:
            return None
        allowed = self._HEAD.get(data[:8])  # the status bits this version knows
        if allowed is None:
            return None
        n = _STATUS.size
        if _CRC.unpack_from(data, n)[0] != zlib.crc32(memoryview(data)[:n]):
            return None
        f = _STATUS.unpack_from(data, 0)
        _, _, seq, time_us, bits, error, missed, stale = f[:8]
        values = f[8:26]
        err = self._ERRORS.get(error)
        if err is None or bits & ~allowed:
            return None
        if not math.isfinite(sum(values)) and not all(map(math.isfinite, values)):  # (a finite sum: all are finite)
            return None
        a = np.array(values)
        return RobotState(seq=seq, time_s=time_us * 1e-6, status=robot_status(bits, err), q=a[0:6], qdot=a[6:12], wrench=a[12:18],
                          received_ns=received_ns, wrench_source=WrenchSource.ROBOT, cmd_missed=missed, cmd_stale=stale)


def robot_state(s: Status, received_ns: int) -> RobotState:
    """A STATUS as the runtime's ``RobotState`` (the wrench is the robot's own F/T reading)."""
    return RobotState(seq=s.seq, time_s=s.time_us * 1e-6, status=robot_status(s.bits, s.error), q=np.array(s.q),
                      qdot=np.array(s.qdot), wrench=np.array(s.wrench), received_ns=received_ns,
                      wrench_source=WrenchSource.ROBOT, cmd_missed=s.cmd_missed, cmd_stale=s.cmd_stale)
