"""Codec of FANUC Stream Motion (option J519), packet for packet as FANUC's own client defines them.

One codec for both ends: the runtime's link (``robots/stream_motion``) and the emulator's controller. Every
numeric field is big-endian; the 256-byte I/O blocks travel as raw bytes (FANUC: little-endian inside). Table
numbers are those of the J519 manual as FANUC's ``packets.hpp`` cites them; offsets are in docs/stream_motion.md.

  START              client -> robot    8 B   type 200 (Table 3.3(a))
  STOP               client -> robot    8 B   type 2   (Table 3.3(d))
  COMMAND            client -> robot  344 B   type 201: seq of the status it answers, last flag, joint angles (deg)
  STATUS v3          robot -> client  388 B   type 202 (Table 3.3(b), no force)
  STATUS v4+         robot -> client  416 B   type 204 (with the force/torque block)
  THRESHOLD request  client -> robot   16 B   type 3   (Table B.3(a)) axis 1-9, 0 velocity / 1 acceleration / 2 jerk
  THRESHOLD reply    robot -> client  184 B   type 3   (Table B.3(b)) 20-entry limit tables, no / full payload
  CAPABILITY         both ways         28 B   type 7 get / 8 set (Tables 1.3, 1.4): cycle (ms), start_move, version
  COMMAND POSITION   request 8 B, reply 84 B, type 4: the position the controller holds as commanded
  GPIO CONFIG        client -> robot  520 B   type 203; result 12 B
  FORCE SENSOR CFG   client -> robot   16 B   type 205 (v4+; no reply)

``decode_from_client`` / ``decode_from_robot`` take any bytes and return a packet or raise a ``ProtocolError``
subclass naming what was wrong; ``try_decode_*`` return the error instead.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass, field

from gac_runtime.common.errors import ProtocolError
from gac_runtime.transport.datagram import (FieldValueError, NonFiniteValueError, PacketLengthError,  # noqa: F401 (shared)
                                            UnknownPacketTypeError, VersionMismatchError, length, try_decode)

AXES = 9  # every joint array carries 9 axes (6 arm axes + up to 3 extended)
IO_SIZE = 256
SUPPORTED_VERSIONS = (3, 4, 5)  # 3: status without force; 4 and later: with it


class PacketType(enum.IntEnum):
    STOP = 2
    THRESHOLD = 3
    COMMAND_POSITION = 4
    GET_CAPABILITY = 7
    SET_CAPABILITY = 8
    START = 200
    COMMAND = 201
    STATUS_V3 = 202
    GPIO_CONFIG = 203
    STATUS = 204
    FORCE_SENSOR_CONFIG = 205


class Status(enum.IntFlag):
    """``status`` byte of the status packet, as FANUC's client reads it."""

    MOTION_POSSIBLE = 0x01  # ready for commands ("waiting")
    COMMAND_RECEIVED = 0x02
    SYSTEM_READY = 0x04
    IN_MOTION = 0x08


class RobotStatusBits(enum.IntFlag):
    """``robot_status`` byte (v3+)."""

    IN_ERROR = 0x01
    TP_ENABLED = 0x02
    E_STOPPED = 0x04


class ContactStop(enum.IntEnum):
    NONE = 0
    SAFE = 1
    STOP = 2
    DSBL = 3
    ESCP = 4


class ThresholdKind(enum.IntEnum):
    VELOCITY = 0  # deg/s
    ACCELERATION = 1  # deg/s^2
    JERK = 2  # deg/s^3


FS_UNSELECTED, FS_EMBEDDED, FS_EXTERNAL, FS_UNAVAILABLE = 0, 1, 2, 0xFFFFFFFF


class StreamMotionError(ProtocolError):
    """A datagram that is not a valid Stream Motion packet, for no reason the shared errors name (a decoder's bug on
    hostile bytes, something that is not bytes)."""


# the datagram errors are transport/datagram.py's, shared by every codec (imported above)


# ----------------------------------------------------------------------------- layouts (big-endian, packed)

_HEADER = struct.Struct(">II")  # packet_type, version_no
_START_STOP = _HEADER  # Table 3.3(a) / 3.3(d)
_THRESHOLD_REQ = struct.Struct(">IIII")  # type, version, axis_number, threshold_type (Table B.3(a))
_THRESHOLD_REPLY = struct.Struct(">IIIIII20f20f")  # + max_cartesian_speed, interval, no_payload, full_payload
_CAPABILITY = struct.Struct(">7I")  # type, version, id, sampling_rate, start_move, available_version, rob_status_use_tcp
_CMD_POS_REQ = _HEADER
_CMD_POS_REPLY = struct.Struct(">III9f9f")  # type, version, time_stamp, position[9], joint_angle[9]
_STATUS_HEAD = struct.Struct(">IIIBBBBI9f9f9ff")  # type .. safety_scale (Table 3.3(b)), 132 B
_FORCE = struct.Struct(">6fI")  # force x y z (N), moment x y z (N m), fs_type: v4+, 28 B
_COMMAND = struct.Struct(">IIIBBH9d")  # type, version, seq, is_last_command, do_motn_ctrl, unused, command_pos[9]
_GPIO_CONFIG = struct.Struct(">II128I")  # type, version, 32 x (command_type, gpio_type, start, length)
_GPIO_RESULT = struct.Struct(">III")  # type, result, ptf
_FORCE_CFG = struct.Struct(">IIII")  # type, version, do_reset, fs_type

SIZES = {
    "start": _START_STOP.size, "stop": _START_STOP.size, "threshold_request": _THRESHOLD_REQ.size,
    "threshold_reply": _THRESHOLD_REPLY.size, "capability": _CAPABILITY.size, "command_position_request": _CMD_POS_REQ.size,
    "command_position_reply": _CMD_POS_REPLY.size, "status_v3": _STATUS_HEAD.size + IO_SIZE,
    "status_v4": _STATUS_HEAD.size + _FORCE.size + IO_SIZE, "command": _COMMAND.size + IO_SIZE,
    "gpio_config": _GPIO_CONFIG.size, "gpio_result": _GPIO_RESULT.size, "force_sensor_config": _FORCE_CFG.size,
}
assert SIZES["status_v3"] == 388 and SIZES["status_v4"] == 416 and SIZES["command"] == 344  # as FANUC's client reads
assert SIZES["threshold_reply"] == 184 and SIZES["capability"] == 28
MAX_PACKET = max(SIZES.values())
_ZERO_IO = bytes(IO_SIZE)


# ----------------------------------------------------------------------------- packets


@dataclass(frozen=True, slots=True)
class Start:
    version: int = 3


@dataclass(frozen=True, slots=True)
class Stop:
    version: int = 3


@dataclass(frozen=True, slots=True)
class ThresholdRequest:
    version: int
    axis: int  # 1..9
    kind: ThresholdKind


@dataclass(frozen=True, slots=True)
class ThresholdReply:
    version: int
    axis: int
    kind: ThresholdKind
    max_cartesian_speed: int  # mm/s
    interval: int
    no_payload: tuple[float, ...]  # 20 entries over speed; deg/s, deg/s^2 or deg/s^3
    full_payload: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class Capability:
    """Get (type 7) or set (type 8) capability, request and reply alike."""

    set: bool
    version: int
    id: int = 1
    sampling_rate_ms: int = 0  # the controller's cycle (read only)
    start_move: int = 0  # 0-9 commands buffered before motion starts
    available_version: int = 0  # the highest version the controller speaks (read only)
    rob_status_use_tcp: int = 0  # status positions: 0 face plate, 1 TCP


@dataclass(frozen=True, slots=True)
class CommandPositionRequest:
    version: int = 1


@dataclass(frozen=True, slots=True)
class CommandPositionReply:
    version: int
    time_stamp_ms: int
    position: tuple[float, ...]
    joint_deg: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class StatusPacket:
    version: int
    seq: int
    status: Status
    robot_status: RobotStatusBits
    contact_stop: ContactStop
    time_stamp_ms: int
    position: tuple[float, ...]  # Cartesian x, y, z (mm), w, p, r (deg), ext
    joint_deg: tuple[float, ...]  # 9 joint angles, deg
    current: tuple[float, ...]  # 9 motor currents
    safety_scale: float  # (0, 1]; 0 in old firmware
    force: tuple[float, ...] | None = None  # v4+: Fx Fy Fz (N), Mx My Mz (N m)
    fs_type: int = FS_UNAVAILABLE
    io: bytes = _ZERO_IO


@dataclass(frozen=True, slots=True)
class Command:
    version: int
    seq: int  # the status it answers
    last: bool
    motion: bool  # do_motn_ctrl: 1 motion, 0 I/O only (a dry run)
    joint_deg: tuple[float, ...]  # 9 targets, deg
    unused: int = 0xFFFF  # FANUC's client sends 0xFFFF
    io: bytes = _ZERO_IO


@dataclass(frozen=True, slots=True)
class GpioConfig:
    version: int
    configs: tuple[int, ...] = field(default=(0,) * 128)


@dataclass(frozen=True, slots=True)
class GpioResult:
    result: int = 0
    ptf: int = 0


@dataclass(frozen=True, slots=True)
class ForceSensorConfig:
    version: int
    do_reset: int
    fs_type: int


FromClient = Start | Stop | Command | ThresholdRequest | Capability | CommandPositionRequest | GpioConfig | ForceSensorConfig
FromRobot = StatusPacket | ThresholdReply | Capability | CommandPositionReply | GpioResult


# ----------------------------------------------------------------------------- encode


def _finite(vals, what: str) -> tuple[float, ...]:
    vals = tuple(float(v) for v in vals)
    if not all(map(math.isfinite, vals)):
        raise NonFiniteValueError(f"{what}: non-finite value in {list(vals)}")
    return vals


def _axes(vals, what: str) -> tuple[float, ...]:
    vals = _finite(vals, what)
    if len(vals) > AXES:
        raise FieldValueError(f"{what}: at most {AXES} axes, got {len(vals)}")
    return vals + (0.0,) * (AXES - len(vals))


def _io(io: bytes) -> bytes:
    if len(io) != IO_SIZE:
        raise FieldValueError(f"io: expected {IO_SIZE} bytes, got {len(io)}")
    return bytes(io)


def encode_start(version: int = 3) -> bytes:
    return _START_STOP.pack(PacketType.START, version)


def encode_stop(version: int = 3) -> bytes:
    return _START_STOP.pack(PacketType.STOP, version)


def encode_threshold_request(version: int, axis: int, kind: ThresholdKind) -> bytes:
    return _THRESHOLD_REQ.pack(PacketType.THRESHOLD, version, axis, int(kind))


def encode_threshold_reply(r: ThresholdReply) -> bytes:
    if len(r.no_payload) != 20 or len(r.full_payload) != 20:
        raise FieldValueError("THRESHOLD reply: 20 entries per table")
    return _THRESHOLD_REPLY.pack(PacketType.THRESHOLD, r.version, r.axis, int(r.kind), r.max_cartesian_speed, r.interval,
                                 *_finite(r.no_payload, "no_payload"), *_finite(r.full_payload, "full_payload"))


def encode_capability(c: Capability) -> bytes:
    return _CAPABILITY.pack(PacketType.SET_CAPABILITY if c.set else PacketType.GET_CAPABILITY, c.version, c.id,
                            c.sampling_rate_ms, c.start_move, c.available_version, c.rob_status_use_tcp)


def encode_command_position_request(version: int = 1) -> bytes:
    return _CMD_POS_REQ.pack(PacketType.COMMAND_POSITION, version)


def encode_command_position_reply(r: CommandPositionReply) -> bytes:
    return _CMD_POS_REPLY.pack(PacketType.COMMAND_POSITION, r.version, r.time_stamp_ms & 0xFFFFFFFF,
                               *_axes(r.position, "position"), *_axes(r.joint_deg, "joint_angle"))


def encode_status(s: StatusPacket) -> bytes:
    head = _STATUS_HEAD.pack(
        PacketType.STATUS if s.version >= 4 else PacketType.STATUS_V3, s.version, s.seq & 0xFFFFFFFF, int(s.status),
        int(s.robot_status), int(s.contact_stop), 0, s.time_stamp_ms & 0xFFFFFFFF, *_axes(s.position, "position"),
        *_axes(s.joint_deg, "joint_angle"), *_axes(s.current, "current"), _finite((s.safety_scale,), "safety_scale")[0])
    if s.version >= 4:
        force = (0.0,) * 6 if s.force is None else _finite(s.force, "force")
        if len(force) != 6:
            raise FieldValueError("STATUS force: 6 values")
        head += _FORCE.pack(*force, s.fs_type & 0xFFFFFFFF)
    return head + _io(s.io)


def encode_command(c: Command) -> bytes:
    return _COMMAND.pack(PacketType.COMMAND, c.version, c.seq & 0xFFFFFFFF, 1 if c.last else 0, 1 if c.motion else 0,
                         c.unused & 0xFFFF, *_axes(c.joint_deg, "command_pos")) + _io(c.io)


def command_buffer() -> bytearray:
    """A reusable COMMAND buffer for ``pack_command_into`` (the hot path sends without allocating)."""
    return bytearray(SIZES["command"])


def pack_command_into(buf: bytearray, version: int, seq: int, joint_deg, last: bool = False, motion: bool = True) -> None:
    """COMMAND into ``buf`` (its I/O block stays as it is: zeros); joint_deg must be finite, 6 to 9 axes."""
    n = len(joint_deg)
    _COMMAND.pack_into(buf, 0, PacketType.COMMAND, version, seq & 0xFFFFFFFF, 1 if last else 0, 1 if motion else 0, 0xFFFF,
                       *joint_deg, *((0.0,) * (AXES - n)))


def encode_gpio_result(r: GpioResult) -> bytes:
    return _GPIO_RESULT.pack(PacketType.GPIO_CONFIG, r.result, r.ptf)


def encode_gpio_config(c: GpioConfig) -> bytes:
    return _GPIO_CONFIG.pack(PacketType.GPIO_CONFIG, c.version, *c.configs)


def encode_force_sensor_config(c: ForceSensorConfig) -> bytes:
    return _FORCE_CFG.pack(PacketType.FORCE_SENSOR_CONFIG, c.version, c.do_reset, c.fs_type)


# ----------------------------------------------------------------------------- decode


def _header(data) -> tuple[int, int, int]:
    n = length(data, StreamMotionError)
    if n < _HEADER.size:
        raise PacketLengthError(f"datagram of {n} B is shorter than the {_HEADER.size} B header")
    t, v = _HEADER.unpack_from(data, 0)
    return t, v, n


def _size(name: str, n: int, want: str) -> None:
    if n != SIZES[want]:
        raise PacketLengthError(f"{name}: {n} B, expected {SIZES[want]} B")


def _version(name: str, v: int) -> None:
    if v not in SUPPORTED_VERSIONS:
        raise VersionMismatchError(f"{name}: version {v}, this codec speaks {', '.join(map(str, SUPPORTED_VERSIONS))}")


def decode_from_client(data) -> FromClient:
    """A datagram a controller receives (what a client sends)."""
    t, v, n = _header(data)
    if t == PacketType.START:
        _size("START", n, "start")
        _version("START", v)
        return Start(v)
    if t == PacketType.STOP:
        _size("STOP", n, "stop")
        return Stop(v)
    if t == PacketType.COMMAND:
        _size("COMMAND", n, "command")
        _version("COMMAND", v)
        f = _COMMAND.unpack_from(data, 0)
        seq, last, motion, unused = f[2], f[3], f[4], f[5]
        pos = tuple(f[6:15])
        if last not in (0, 1) or motion not in (0, 1):
            raise FieldValueError(f"COMMAND: is_last_command {last} and do_motn_ctrl {motion} must be 0 or 1")
        _finite(pos, "COMMAND.command_pos")
        return Command(v, seq, bool(last), bool(motion), pos, unused, bytes(data[_COMMAND.size:]))
    if t == PacketType.THRESHOLD:
        _size("THRESHOLD request", n, "threshold_request")
        _, _, axis, kind = _THRESHOLD_REQ.unpack_from(data, 0)
        if not 1 <= axis <= AXES:
            raise FieldValueError(f"THRESHOLD request: axis_number {axis}, expected 1..{AXES}")
        try:
            k = ThresholdKind(kind)
        except ValueError:
            raise FieldValueError(f"THRESHOLD request: threshold_type {kind}, expected 0, 1 or 2") from None
        return ThresholdRequest(v, axis, k)
    if t in (PacketType.GET_CAPABILITY, PacketType.SET_CAPABILITY):
        _size("CAPABILITY", n, "capability")
        f = _CAPABILITY.unpack_from(data, 0)
        if t == PacketType.SET_CAPABILITY and not 0 <= f[4] <= 9:
            raise FieldValueError(f"SET CAPABILITY: start_move {f[4]}, expected 0..9")
        return Capability(t == PacketType.SET_CAPABILITY, *f[1:])
    if t == PacketType.COMMAND_POSITION:
        _size("COMMAND POSITION request", n, "command_position_request")
        return CommandPositionRequest(v)
    if t == PacketType.GPIO_CONFIG:
        _size("GPIO CONFIG", n, "gpio_config")
        return GpioConfig(v, tuple(_GPIO_CONFIG.unpack_from(data, 0)[2:]))
    if t == PacketType.FORCE_SENSOR_CONFIG:
        _size("FORCE SENSOR CONFIG", n, "force_sensor_config")
        _, _, reset, fs = _FORCE_CFG.unpack_from(data, 0)
        return ForceSensorConfig(v, reset, fs)
    raise UnknownPacketTypeError(f"unknown Stream Motion packet type {t} from a client ({n} B)")


def decode_from_robot(data) -> FromRobot:
    """A datagram a client receives (what a controller sends)."""
    t, v, n = _header(data)
    if t in (PacketType.STATUS, PacketType.STATUS_V3):
        want = "status_v4" if t == PacketType.STATUS else "status_v3"
        _size("STATUS", n, want)
        if (t == PacketType.STATUS) != (v >= 4):
            raise VersionMismatchError(f"STATUS: type {t} with version {v} (202 is v3, 204 is v4+)")
        _version("STATUS", v)
        f = _STATUS_HEAD.unpack_from(data, 0)
        seq, st, rst, cs, ts = f[2], f[3], f[4], f[5], f[7]
        position, joints, current, scale = tuple(f[8:17]), tuple(f[17:26]), tuple(f[26:35]), f[35]
        _finite(joints, "STATUS.joint_angle")
        _finite(position, "STATUS.position")
        _finite(current, "STATUS.current")
        _finite((scale,), "STATUS.safety_scale")
        try:
            contact = ContactStop(cs)
        except ValueError:
            raise FieldValueError(f"STATUS.contact_stop_status: {cs}, expected 0..4") from None
        force, fs, off = None, FS_UNAVAILABLE, _STATUS_HEAD.size
        if t == PacketType.STATUS:
            *force, fs = _FORCE.unpack_from(data, off)
            force = tuple(force)
            off += _FORCE.size
            _finite(force, "STATUS.force")  # whatever fs_type says: a NaN there is a corrupted datagram
        return StatusPacket(v, seq, Status(st & 0x0F), RobotStatusBits(rst & 0x07), contact, ts, position, joints, current,
                           scale, force, fs, bytes(data[off:]))
    if t == PacketType.THRESHOLD:
        _size("THRESHOLD reply", n, "threshold_reply")
        f = _THRESHOLD_REPLY.unpack_from(data, 0)
        try:
            kind = ThresholdKind(f[3])
        except ValueError:
            raise FieldValueError(f"THRESHOLD reply: threshold_type {f[3]}") from None
        tables = (tuple(f[6:26]), tuple(f[26:46]))
        for tab, name in zip(tables, ("no_payload", "full_payload")):
            _finite(tab, f"THRESHOLD reply.{name}")
        return ThresholdReply(f[1], f[2], kind, f[4], f[5], *tables)
    if t in (PacketType.GET_CAPABILITY, PacketType.SET_CAPABILITY):
        _size("CAPABILITY reply", n, "capability")
        f = _CAPABILITY.unpack_from(data, 0)
        return Capability(t == PacketType.SET_CAPABILITY, *f[1:])
    if t == PacketType.COMMAND_POSITION:
        _size("COMMAND POSITION reply", n, "command_position_reply")
        f = _CMD_POS_REPLY.unpack_from(data, 0)
        return CommandPositionReply(f[1], f[2], _finite(f[3:12], "COMMAND POSITION.position"),
                                    _finite(f[12:21], "COMMAND POSITION.joint_angle"))
    if t == PacketType.GPIO_CONFIG and n == SIZES["gpio_result"]:
        _, result, ptf = _GPIO_RESULT.unpack_from(data, 0)
        return GpioResult(result, ptf)
    raise UnknownPacketTypeError(f"unknown Stream Motion packet type {t} from a robot ({n} B)")


def try_decode_from_client(data) -> FromClient | ProtocolError:
    return try_decode(decode_from_client, data, error=StreamMotionError)


def try_decode_from_robot(data) -> FromRobot | ProtocolError:
    return try_decode(decode_from_robot, data, error=StreamMotionError)
