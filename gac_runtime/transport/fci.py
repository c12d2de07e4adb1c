"""Codec of Franka's FCI (research interface version 10, libfranka 0.21.x), struct for struct as libfranka packs them.

One codec for both ends: the emulated FR3 (``emulator/fci_server``) and the tests that read its bytes. The runtime's
Franka link speaks FCI through Franka's own library (pylibfranka), not through this module. Little-endian, packed
(``#pragma pack(push, 1)``). Struct and field names are libfranka's ``research_interface/robot/service_types.h``
(TCP, port 1337) and ``rbk_types.h`` (UDP); offsets and a worked example are in docs/franka.md.

  TCP   header {u32 command, u32 command_id, u32 size incl. header}                         12 B
        Connect       request {u16 version, u16 udp_port}                                    16 B
                      response {u8 status, u16 version}                                      15 B
        Move          request {u32 controller_mode, u32 motion_generator_mode, 2 x {f64 translation, rotation,
                               elbow} deviations, u8 async, f64[7]}                         125 B
                      two responses {u8 status}: kMotionStarted, then how the motion ended   13 B
        GetRobotModel request: the header; response {u8 status} + the URDF text
        every other command: its fields as f64 arrays; response {u8 status}                 13 B
  UDP   RobotState    robot -> client, u64 message_id + 320 f32 + modes, errors, mode, rate 1377 B
        RobotCommand  client -> robot, u64 message_id (the state answered) + f64 commands    371 B
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass, field

import numpy as np

from gac_runtime.transport.datagram import (FieldValueError, NonFiniteValueError, PacketLengthError,  # noqa: F401 (shared)
                                            UnknownPacketTypeError, VersionMismatchError, length, try_decode)

VERSION = 10  # libfranka 0.21.x: research_interface::robot::kVersion
COMMAND_PORT = 1337  # libfranka connects here, always
DOF = 7


class Command(enum.IntEnum):
    """research_interface::robot::Command (v10: GetRobotModel is 11, no LoadModelLibrary)."""

    CONNECT = 0
    MOVE = 1
    STOP_MOVE = 2
    SET_COLLISION_BEHAVIOR = 3
    SET_JOINT_IMPEDANCE = 4
    SET_CARTESIAN_IMPEDANCE = 5
    SET_GUIDING_MODE = 6
    SET_EE_TO_K = 7
    SET_NE_TO_EE = 8
    SET_LOAD = 9
    AUTOMATIC_ERROR_RECOVERY = 10
    GET_ROBOT_MODEL = 11


class ConnectStatus(enum.IntEnum):
    SUCCESS = 0
    INCOMPATIBLE_LIBRARY_VERSION = 1


class MoveStatus(enum.IntEnum):
    """Move::Status: the first reply is MOTION_STARTED (or a rejection), the second how the motion ended."""

    SUCCESS = 0
    MOTION_STARTED = 1
    PREEMPTED = 2
    PREEMPTED_DUE_TO_ACTIVATED_SAFETY_FUNCTIONS = 3
    COMMAND_REJECTED_DUE_TO_ACTIVATED_SAFETY_FUNCTIONS = 4
    COMMAND_NOT_POSSIBLE_REJECTED = 5
    START_AT_SINGULAR_POSE_REJECTED = 6
    INVALID_ARGUMENT_REJECTED = 7
    REFLEX_ABORTED = 8
    EMERGENCY_ABORTED = 9
    INPUT_ERROR_ABORTED = 10
    ABORTED = 11


class GetterSetterStatus(enum.IntEnum):
    """The status of every other command's reply (StopMove, Set*, AutomaticErrorRecovery, GetRobotModel)."""

    SUCCESS = 0
    COMMAND_NOT_POSSIBLE_REJECTED = 1
    INVALID_ARGUMENT_REJECTED = 2
    COMMAND_REJECTED_DUE_TO_ACTIVATED_SAFETY_FUNCTIONS = 3
    ABORTED = 4


class MoveControllerMode(enum.IntEnum):
    """Move::ControllerMode, as the request carries it."""

    JOINT_IMPEDANCE = 0
    CARTESIAN_IMPEDANCE = 1
    EXTERNAL_CONTROLLER = 2


class MoveMotionGeneratorMode(enum.IntEnum):
    """Move::MotionGeneratorMode, as the request carries it."""

    JOINT_POSITION = 0
    JOINT_VELOCITY = 1
    CARTESIAN_POSITION = 2
    CARTESIAN_VELOCITY = 3
    NONE = 4


class ControllerMode(enum.IntEnum):
    """The state's controller_mode (rbk_types.h)."""

    JOINT_IMPEDANCE = 0
    CARTESIAN_IMPEDANCE = 1
    EXTERNAL_CONTROLLER = 2
    OTHER = 3


class MotionGeneratorMode(enum.IntEnum):
    """The state's motion_generator_mode (rbk_types.h): the request's plus one, 0 idle."""

    IDLE = 0
    JOINT_POSITION = 1
    JOINT_VELOCITY = 2
    CARTESIAN_POSITION = 3
    CARTESIAN_VELOCITY = 4
    NONE = 5


class RobotMode(enum.IntEnum):
    OTHER = 0
    IDLE = 1
    MOVE = 2
    GUIDING = 3
    REFLEX = 4
    USER_STOPPED = 5
    AUTOMATIC_ERROR_RECOVERY = 6


# The 41 error flags of the state's errors and reflex_reason arrays, by index, as libfranka names them (each index
# read back through pylibfranka 0.21.3's own RobotState.current_errors with that one flag set; tests/test_fci.py)
ERRORS = (
    "joint_position_limits_violation", "cartesian_position_limits_violation", "self_collision_avoidance_violation",
    "joint_velocity_violation", "cartesian_velocity_violation", "force_control_safety_violation", "joint_reflex",
    "cartesian_reflex", "max_goal_pose_deviation_violation", "max_path_pose_deviation_violation",
    "cartesian_velocity_profile_safety_violation", "joint_position_motion_generator_start_pose_invalid",
    "joint_motion_generator_position_limits_violation", "joint_motion_generator_velocity_limits_violation",
    "joint_motion_generator_velocity_discontinuity", "joint_motion_generator_acceleration_discontinuity",
    "cartesian_position_motion_generator_start_pose_invalid", "cartesian_motion_generator_elbow_limit_violation",
    "cartesian_motion_generator_velocity_limits_violation", "cartesian_motion_generator_velocity_discontinuity",
    "cartesian_motion_generator_acceleration_discontinuity", "cartesian_motion_generator_elbow_sign_inconsistent",
    "cartesian_motion_generator_start_elbow_invalid", "force_controller_desired_force_tolerance_violation",
    "start_elbow_sign_inconsistent", "communication_constraints_violation", "power_limit_violation",
    "cartesian_motion_generator_joint_position_limits_violation",
    "cartesian_motion_generator_joint_velocity_limits_violation",
    "cartesian_motion_generator_joint_velocity_discontinuity",
    "cartesian_motion_generator_joint_acceleration_discontinuity",
    "cartesian_position_motion_generator_invalid_frame_flag", "controller_torque_discontinuity",
    "joint_p2p_insufficient_torque_for_planning", "tau_J_range_violation", "instability_detected",
    "joint_move_in_wrong_direction", "cartesian_spline_motion_generator_violation",
    "joint_via_motion_generator_planning_joint_limit_violation", "base_acceleration_initialization_timeout",
    "base_acceleration_invalid_reading",
)
N_ERRORS = 41
ERROR_INDEX = {name: i for i, name in enumerate(ERRORS)}

# ------------------------------------------------------------------ TCP
_HEADER = struct.Struct("<III")
HEADER_SIZE = _HEADER.size
_CONNECT_REQUEST = struct.Struct("<HH")
_CONNECT_RESPONSE = struct.Struct("<BH")
_MOVE_REQUEST = struct.Struct("<II3d3dB7d")
_STATUS = struct.Struct("<B")
# the requests that carry arrays of f64, by command: their lengths (SetCollisionBehavior: lower/upper torque
# thresholds in acceleration and nominal phases, 4 x 7, then the force thresholds likewise, 4 x 6)
_F64_REQUESTS = {Command.SET_COLLISION_BEHAVIOR: 4 * 7 + 4 * 6, Command.SET_JOINT_IMPEDANCE: 7,
                 Command.SET_CARTESIAN_IMPEDANCE: 6, Command.SET_EE_TO_K: 16, Command.SET_NE_TO_EE: 16,
                 Command.SET_LOAD: 1 + 3 + 9}
_BARE_REQUESTS = (Command.STOP_MOVE, Command.AUTOMATIC_ERROR_RECOVERY, Command.GET_ROBOT_MODEL)
_GUIDING_REQUEST = struct.Struct("<7?")


@dataclass(frozen=True)
class Header:
    command: int
    command_id: int
    size: int  # bytes of the whole message, header included


def encode_header(command: int, command_id: int, payload_size: int) -> bytes:
    return _HEADER.pack(int(command), command_id, HEADER_SIZE + payload_size)


def decode_header(data: bytes) -> Header:
    if length(data, PacketLengthError) != HEADER_SIZE:
        raise PacketLengthError(f"FCI header of {len(data)} B, expected {HEADER_SIZE}")
    h = Header(*_HEADER.unpack(data))
    if h.size < HEADER_SIZE or h.size > 1 << 20:
        raise FieldValueError(f"FCI message size {h.size} B outside {HEADER_SIZE}..1 MiB")
    return h


@dataclass(frozen=True)
class ConnectRequest:
    version: int
    udp_port: int


@dataclass(frozen=True)
class MoveRequest:
    controller_mode: MoveControllerMode
    motion_generator_mode: MoveMotionGeneratorMode
    path_deviation: tuple[float, float, float]  # translation m, rotation rad, elbow rad
    goal_deviation: tuple[float, float, float]
    use_async: bool = False
    target: tuple[float, ...] = (0.0,) * 7


@dataclass(frozen=True)
class Request:
    """A request without a struct of its own: its command and its f64 values (or its bools, SetGuidingMode)."""

    command: Command
    values: tuple = ()


def decode_request(header: Header, payload: bytes) -> ConnectRequest | MoveRequest | Request:
    """One TCP request's payload (the bytes after its header), or a ProtocolError naming what was wrong."""
    n = length(payload, PacketLengthError)
    try:
        cmd = Command(header.command)
    except ValueError:
        raise UnknownPacketTypeError(f"FCI command {header.command} (known: 0..11)") from None
    if header.size != HEADER_SIZE + n:
        raise PacketLengthError(f"{cmd.name}: header says {header.size} B, got {HEADER_SIZE + n}")
    if cmd == Command.CONNECT:
        _sized(n, _CONNECT_REQUEST.size, cmd)
        return ConnectRequest(*_CONNECT_REQUEST.unpack(payload))
    if cmd == Command.MOVE:
        _sized(n, _MOVE_REQUEST.size, cmd)
        v = _MOVE_REQUEST.unpack(payload)
        try:
            cm, mg = MoveControllerMode(v[0]), MoveMotionGeneratorMode(v[1])
        except ValueError:
            raise FieldValueError(f"Move: controller mode {v[0]} (0..2) or motion generator mode {v[1]} (0..4)") from None
        _finite(v[2:8], cmd)
        return MoveRequest(cm, mg, tuple(v[2:5]), tuple(v[5:8]), bool(v[8]), tuple(v[9:16]))
    if cmd in _BARE_REQUESTS:
        _sized(n, 0, cmd)
        return Request(cmd)
    if cmd == Command.SET_GUIDING_MODE:
        _sized(n, _GUIDING_REQUEST.size, cmd)
        return Request(cmd, _GUIDING_REQUEST.unpack(payload))
    k = _F64_REQUESTS[cmd]
    _sized(n, 8 * k, cmd)
    values = struct.unpack(f"<{k}d", payload)
    _finite(values, cmd)
    return Request(cmd, values)


def encode_request(command_id: int, request: ConnectRequest | MoveRequest | Request) -> bytes:
    """A client's request (what libfranka sends; the tests' own client speaks it)."""
    if isinstance(request, ConnectRequest):
        body, cmd = _CONNECT_REQUEST.pack(request.version, request.udp_port), Command.CONNECT
    elif isinstance(request, MoveRequest):
        body = _MOVE_REQUEST.pack(int(request.controller_mode), int(request.motion_generator_mode), *request.path_deviation,
                                  *request.goal_deviation, int(request.use_async), *request.target)
        cmd = Command.MOVE
    elif request.command == Command.SET_GUIDING_MODE:
        body, cmd = _GUIDING_REQUEST.pack(*request.values), request.command
    else:
        body, cmd = struct.pack(f"<{len(request.values)}d", *request.values), request.command
    return encode_header(cmd, command_id, len(body)) + body


def encode_connect_response(command_id: int, status: ConnectStatus, version: int = VERSION) -> bytes:
    return encode_header(Command.CONNECT, command_id, _CONNECT_RESPONSE.size) + _CONNECT_RESPONSE.pack(int(status), version)


def encode_status_response(command: Command, command_id: int, status: int, extra: bytes = b"") -> bytes:
    """A reply carrying one status byte (and, for GetRobotModel, the URDF after it)."""
    return encode_header(command, command_id, 1 + len(extra)) + _STATUS.pack(int(status)) + extra


def decode_response(header: Header, payload: bytes) -> tuple[int, ...] | tuple[int, bytes]:
    """A reply's (status,) / (status, version) (Connect) / (status, urdf bytes) (GetRobotModel)."""
    if header.command == Command.CONNECT:
        _sized(len(payload), _CONNECT_RESPONSE.size, Command.CONNECT)
        return _CONNECT_RESPONSE.unpack(payload)
    if len(payload) < 1:
        raise PacketLengthError(f"command {header.command}: empty reply")
    if header.command == Command.GET_ROBOT_MODEL:
        return payload[0], bytes(payload[1:])
    _sized(len(payload), 1, header.command)
    return (payload[0],)


# ------------------------------------------------------------------ UDP
# rbk_types.h RobotState (v10: every array f32): the fields in wire order with their lengths
STATE_FIELDS = (
    ("O_T_EE", 16), ("O_T_EE_d", 16), ("F_T_EE", 16), ("EE_T_K", 16), ("F_T_NE", 16), ("NE_T_EE", 16),
    ("m_ee", 1), ("I_ee", 9), ("F_x_Cee", 3), ("m_load", 1), ("I_load", 9), ("F_x_Cload", 3),
    ("elbow", 2), ("elbow_d", 2),
    ("tau_J", 7), ("tau_J_d", 7), ("dtau_J", 7), ("q", 7), ("q_d", 7), ("dq", 7), ("dq_d", 7), ("ddq_d", 7),
    ("joint_contact", 7), ("cartesian_contact", 6), ("joint_collision", 7), ("cartesian_collision", 6),
    ("tau_ext_hat_filtered", 7), ("O_F_ext_hat_K", 6), ("K_F_ext_hat_K", 6), ("O_dP_EE_d", 6),
    ("O_ddP_O", 3), ("elbow_c", 2), ("delbow_c", 2), ("ddelbow_c", 2),
    ("O_T_EE_c", 16), ("O_dP_EE_c", 6), ("O_ddP_EE_c", 6), ("theta", 7), ("dtheta", 7),
    ("accelerometer_top", 18), ("accelerometer_bottom", 18),
)
N_FLOATS = sum(n for _, n in STATE_FIELDS)  # 320
_STATE = struct.Struct(f"<Q{N_FLOATS}fBB{N_ERRORS}B{N_ERRORS}BBf")
STATE_SIZE = _STATE.size  # 1377
OFFSETS: dict[str, int] = {}
_o = 8
for _name, _n in STATE_FIELDS:
    OFFSETS[_name] = _o
    _o += 4 * _n
OFFSETS.update(motion_generator_mode=_o, controller_mode=_o + 1, errors=_o + 2, reflex_reason=_o + 2 + N_ERRORS,
               robot_mode=_o + 2 + 2 * N_ERRORS, control_command_success_rate=_o + 3 + 2 * N_ERRORS)
_SLICES: dict[str, slice] = {}
_i = 0
for _name, _n in STATE_FIELDS:
    _SLICES[_name] = slice(_i, _i + _n)
    _i += _n


@dataclass
class RobotState:
    """One state datagram: ``floats`` holds the 320 f32 values in wire order (read a field with ``get``)."""

    message_id: int
    floats: np.ndarray = field(default_factory=lambda: np.zeros(N_FLOATS))
    motion_generator_mode: int = MotionGeneratorMode.IDLE
    controller_mode: int = ControllerMode.JOINT_IMPEDANCE
    errors: tuple[bool, ...] = (False,) * N_ERRORS
    reflex_reason: tuple[bool, ...] = (False,) * N_ERRORS
    robot_mode: int = RobotMode.IDLE
    control_command_success_rate: float = 0.0

    def get(self, name: str) -> np.ndarray:
        return self.floats[_SLICES[name]]

    def set(self, name: str, values) -> None:
        self.floats[_SLICES[name]] = values


def encode_state(s: RobotState) -> bytes:
    return _STATE.pack(s.message_id, *s.floats.tolist(), int(s.motion_generator_mode), int(s.controller_mode),
                       *map(int, s.errors), *map(int, s.reflex_reason), int(s.robot_mode), s.control_command_success_rate)


def decode_state(data: bytes) -> RobotState:
    if length(data, PacketLengthError) != STATE_SIZE:
        raise PacketLengthError(f"FCI RobotState of {len(data)} B, expected {STATE_SIZE}")
    v = _STATE.unpack(data)
    floats = np.array(v[1:1 + N_FLOATS])
    i = 1 + N_FLOATS
    return RobotState(v[0], floats, v[i], v[i + 1], tuple(map(bool, v[i + 2:i + 2 + N_ERRORS])),
                      tuple(map(bool, v[i + 2 + N_ERRORS:i + 2 + 2 * N_ERRORS])), v[-2], v[-1])


# rbk_types.h RobotCommand: MotionGeneratorCommand {q_c[7], dq_c[7], O_T_EE_c[16], O_dP_EE_c[6], elbow_c[2] f64,
# bool valid_elbow, bool motion_generation_finished}, then ControllerCommand {tau_J_d[7] f64, bool
# torque_command_finished}
_COMMAND = struct.Struct("<Q7d7d16d6d2d??7d?")
COMMAND_SIZE = _COMMAND.size  # 371


@dataclass(frozen=True)
class RobotCommand:
    message_id: int  # the state this command answers
    q_c: tuple[float, ...] = (0.0,) * 7
    dq_c: tuple[float, ...] = (0.0,) * 7
    O_T_EE_c: tuple[float, ...] = (0.0,) * 16
    O_dP_EE_c: tuple[float, ...] = (0.0,) * 6
    elbow_c: tuple[float, float] = (0.0, 0.0)
    valid_elbow: bool = False
    motion_generation_finished: bool = False
    tau_J_d: tuple[float, ...] = (0.0,) * 7
    torque_command_finished: bool = False


def encode_command(c: RobotCommand) -> bytes:
    return _COMMAND.pack(c.message_id, *c.q_c, *c.dq_c, *c.O_T_EE_c, *c.O_dP_EE_c, *c.elbow_c, c.valid_elbow,
                         c.motion_generation_finished, *c.tau_J_d, c.torque_command_finished)


def decode_command(data: bytes) -> RobotCommand:
    """A client's command datagram, or a ProtocolError: its size, a non-finite joint velocity or torque."""
    if length(data, PacketLengthError) != COMMAND_SIZE:
        raise PacketLengthError(f"FCI RobotCommand of {len(data)} B, expected {COMMAND_SIZE}")
    v = _COMMAND.unpack(data)
    c = RobotCommand(v[0], v[1:8], v[8:15], v[15:31], v[31:37], v[37:39], v[39], v[40], v[41:48], v[48])
    if not all(map(math.isfinite, c.dq_c + c.tau_J_d + c.q_c)):
        raise NonFiniteValueError("FCI RobotCommand: a NaN or an infinity in q_c, dq_c or tau_J_d")
    return c


def try_decode_command(data) -> RobotCommand | PacketLengthError | NonFiniteValueError:
    return try_decode(decode_command, data)


def column_major(g: np.ndarray) -> np.ndarray:
    """A 4x4 pose as FCI carries it (column-major, 16 values)."""
    return np.asarray(g, dtype=float).T.reshape(16)


def _sized(n: int, expected: int, cmd) -> None:
    if n != expected:
        name = cmd.name if isinstance(cmd, Command) else f"command {cmd}"
        raise PacketLengthError(f"{name}: payload of {n} B, expected {expected}")


def _finite(values, cmd: Command) -> None:
    if not all(map(math.isfinite, values)):
        raise NonFiniteValueError(f"{cmd.name}: a NaN or an infinity")
