"""Codec of Universal Robots' RTDE (protocol version 2) and its typed variable table, as UR's "Real-Time Data Exchange
(RTDE) Guide" defines them and ur_rtde 1.6.5 speaks them (vendors.md section 2, docs/ur.md).

One codec for both ends: the emulated UR controller (``emulator/rtde_server``) and the tests that read its bytes. The
runtime's UR link speaks RTDE through ur_rtde, not through this module. Big-endian, over TCP port 30004.

  header   {u16 size incl. header, u8 type}                                                     3 B
  V  86    request protocol version  {u16 version}            reply {u8 accepted}
  v  118   get controller version    {}                        reply {u32 major, minor, bugfix, build}
  O  79    setup outputs             {f64 frequency, names}    reply {u8 recipe id, types}
  I  73    setup inputs              {names}                   reply {u8 recipe id, types}
  S  83    start                     {}                        reply {u8 accepted}
  P  80    pause                     {}                        reply {u8 accepted}
  U  85    data package              {u8 recipe id, the recipe's values in its order}
  M  77    text message (v2)         {u8 length, message, u8 length, source, u8 warning level}
names and types are comma-separated ASCII; an output name the controller does not have is typed NOT_FOUND, an input
another interface holds (EtherNet/IP, PROFINET, MODBUS) IN_USE, and the recipe id is then 0.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass

from gac_runtime.transport.datagram import FieldValueError, NonFiniteValueError, PacketLengthError, length

PORT = 30004  # RTDE
DASHBOARD_PORT = 29999  # the dashboard server (text lines)
SCRIPT_PORT = 30003  # the realtime interface, where a client sends URScript
PROTOCOL_VERSION = 2
HEADER = struct.Struct(">HB")
HEADER_SIZE = HEADER.size
MAX_PACKET = 65535  # the u16 size field
NOT_FOUND, IN_USE = "NOT_FOUND", "IN_USE"


class Type(enum.IntEnum):
    """The packet types (RTDE guide, "Protocol")."""

    REQUEST_PROTOCOL_VERSION = 86  # V
    GET_URCONTROL_VERSION = 118  # v
    TEXT_MESSAGE = 77  # M
    DATA_PACKAGE = 85  # U
    CONTROL_PACKAGE_SETUP_OUTPUTS = 79  # O
    CONTROL_PACKAGE_SETUP_INPUTS = 73  # I
    CONTROL_PACKAGE_START = 83  # S
    CONTROL_PACKAGE_PAUSE = 80  # P


# the RTDE guide's data types: their struct format (big-endian) and how many values each carries
FORMATS = {"BOOL": "?", "UINT8": "B", "UINT32": "I", "UINT64": "Q", "INT32": "i", "DOUBLE": "d",
           "VECTOR3D": "3d", "VECTOR6D": "6d", "VECTOR6INT32": "6i", "VECTOR6UINT32": "6I"}
WIDTH = {"VECTOR3D": 3, "VECTOR6D": 6, "VECTOR6INT32": 6, "VECTOR6UINT32": 6}


def _registers(prefix: str, kind: str, n: int) -> dict[str, str]:
    return {f"{prefix}_{i}": kind for i in range(n)}


# Controller outputs (RTDE guide, "Field names and associated types", PolyScope 5.23): every name ur_rtde's interfaces
# ask for, typed as the controller types them
OUTPUTS: dict[str, str] = {
    "timestamp": "DOUBLE", "target_q": "VECTOR6D", "target_qd": "VECTOR6D", "target_qdd": "VECTOR6D",
    "target_current": "VECTOR6D", "target_moment": "VECTOR6D", "actual_q": "VECTOR6D", "actual_qd": "VECTOR6D",
    "actual_qdd": "VECTOR6D", "actual_current": "VECTOR6D", "actual_current_window": "VECTOR6D",
    "actual_current_as_torque": "VECTOR6D", "joint_control_output": "VECTOR6D", "actual_TCP_pose": "VECTOR6D",
    "actual_TCP_speed": "VECTOR6D", "actual_TCP_force": "VECTOR6D", "target_TCP_pose": "VECTOR6D",
    "target_TCP_speed": "VECTOR6D", "actual_digital_input_bits": "UINT64", "joint_temperatures": "VECTOR6D",
    "actual_execution_time": "DOUBLE", "robot_mode": "INT32", "joint_mode": "VECTOR6INT32", "safety_mode": "INT32",
    "safety_status": "INT32", "actual_tool_accelerometer": "VECTOR3D", "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE", "actual_momentum": "DOUBLE", "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE", "actual_robot_current": "DOUBLE", "actual_joint_voltage": "VECTOR6D",
    "actual_digital_output_bits": "UINT64", "runtime_state": "UINT32", "elbow_position": "VECTOR3D",
    "elbow_velocity": "VECTOR3D", "robot_status_bits": "UINT32", "safety_status_bits": "UINT32",
    "analog_io_types": "UINT32", "standard_analog_input0": "DOUBLE", "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE", "standard_analog_output1": "DOUBLE", "io_current": "DOUBLE",
    "euromap67_input_bits": "UINT32", "euromap67_output_bits": "UINT32", "euromap67_24V_voltage": "DOUBLE",
    "euromap67_24V_current": "DOUBLE", "tool_mode": "UINT32", "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE", "tool_analog_input1": "DOUBLE", "tool_output_voltage": "INT32",
    "tool_output_current": "DOUBLE", "tool_temperature": "DOUBLE", "tcp_force_scalar": "DOUBLE",
    "output_bit_registers0_to_31": "UINT32", "output_bit_registers32_to_63": "UINT32",
    "input_bit_registers0_to_31": "UINT32", "input_bit_registers32_to_63": "UINT32",
    "tool_output_mode": "UINT8", "tool_digital_output0_mode": "UINT8", "tool_digital_output1_mode": "UINT8",
    "payload": "DOUBLE", "payload_cog": "VECTOR3D", "payload_inertia": "VECTOR6D", "script_control_line": "UINT32",
    "ft_raw_wrench": "VECTOR6D", "joint_position_deviation_ratio": "DOUBLE", "collision_detection_ratio": "DOUBLE",
    **_registers("output_int_register", "INT32", 48), **_registers("output_double_register", "DOUBLE", 48),
    **_registers("input_int_register", "INT32", 48), **_registers("input_double_register", "DOUBLE", 48),
}
# Controller inputs (the same table): what a client may write
INPUTS: dict[str, str] = {
    "speed_slider_mask": "UINT32", "speed_slider_fraction": "DOUBLE", "standard_digital_output_mask": "UINT8",
    "standard_digital_output": "UINT8", "configurable_digital_output_mask": "UINT8",
    "configurable_digital_output": "UINT8", "tool_digital_output_mask": "UINT8", "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8", "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE", "standard_analog_output_1": "DOUBLE",
    "input_bit_registers0_to_31": "UINT32", "input_bit_registers32_to_63": "UINT32",
    "external_force_torque": "VECTOR6D",
    **_registers("input_int_register", "INT32", 48), **_registers("input_double_register", "DOUBLE", 48),
}


@dataclass(frozen=True)
class Packet:
    """One packet: its type and payload (the bytes after the header)."""

    type: int
    payload: bytes


def encode(ptype: int, payload: bytes = b"") -> bytes:
    """A packet: header (size incl. itself, type) + payload."""
    n = HEADER_SIZE + len(payload)
    if n > MAX_PACKET:
        raise FieldValueError(f"RTDE packet of {n} B: at most {MAX_PACKET}")
    return HEADER.pack(n, int(ptype)) + payload


def split(buffer: bytearray) -> list[Packet]:
    """The whole packets at the front of a stream buffer, removed from it (a partial one stays); PacketLengthError for
    a size field shorter than the header (the stream cannot be resynchronised: the connection ends)."""
    out = []
    while len(buffer) >= HEADER_SIZE:
        size, ptype = HEADER.unpack_from(buffer)
        if size < HEADER_SIZE:
            raise PacketLengthError(f"RTDE size field {size} < the {HEADER_SIZE} B header")
        if len(buffer) < size:
            break
        out.append(Packet(ptype, bytes(buffer[HEADER_SIZE:size])))
        del buffer[:size]
    return out


# ---------------------------------------------------------------------------------------------------- requests
def decode_protocol_version(payload: bytes) -> int:
    if length(payload, PacketLengthError) != 2:
        raise PacketLengthError(f"V: {len(payload)} B, expected 2")
    return struct.unpack(">H", payload)[0]


def decode_setup_outputs(payload: bytes, version: int = PROTOCOL_VERSION) -> tuple[float, list[str]]:
    """O request: (frequency Hz, names); version 1 carries names only (frequency 125 Hz)."""
    if version == 1:
        return 125.0, _names(payload)
    if length(payload, PacketLengthError) < 8:
        raise PacketLengthError(f"O: {len(payload)} B, expected a frequency and names")
    f = struct.unpack_from(">d", payload)[0]
    if not math.isfinite(f):
        raise NonFiniteValueError(f"O: frequency {f}")
    return f, _names(payload[8:])


def decode_setup_inputs(payload: bytes) -> list[str]:
    return _names(payload)


def _names(b: bytes) -> list[str]:
    try:
        text = b.decode("ascii")
    except UnicodeDecodeError:
        raise FieldValueError("variable names are not ASCII") from None
    names = [n.strip() for n in text.split(",")]
    while names and names[-1] == "":  # ur_rtde ends the list with a comma
        names.pop()
    if not names or any(not n for n in names):
        raise FieldValueError(f"variable names {text!r}: an empty name")
    return names


# ---------------------------------------------------------------------------------------------------- replies
def encode_accepted(ptype: int, ok: bool) -> bytes:
    return encode(ptype, struct.pack(">B", 1 if ok else 0))


def encode_controller_version(major: int, minor: int, bugfix: int, build: int) -> bytes:
    return encode(Type.GET_URCONTROL_VERSION, struct.pack(">IIII", major, minor, bugfix, build))


def encode_setup_reply(ptype: int, recipe_id: int, types: list[str]) -> bytes:
    return encode(ptype, struct.pack(">B", recipe_id) + ",".join(types).encode("ascii"))


def encode_text_message(message: str, source: str = "gac_runtime", level: int = 0) -> bytes:
    """M (protocol 2): message, source and warning level (0 exception, 1 error, 2 warning, 3 info)."""
    m, s = message.encode()[:255], source.encode()[:255]
    return encode(Type.TEXT_MESSAGE, struct.pack(">B", len(m)) + m + struct.pack(">B", len(s)) + s +
                  struct.pack(">B", level))


def decode_setup_reply(payload: bytes) -> tuple[int, list[str]]:
    if length(payload, PacketLengthError) < 1:
        raise PacketLengthError("setup reply: no recipe id")
    return payload[0], payload[1:].decode("ascii").split(",")


# ---------------------------------------------------------------------------------------------------- recipes
class Recipe:
    """A setup recipe: its id, names and types, and the struct that packs its values in order."""

    def __init__(self, recipe_id: int, names: list[str], types: list[str], frequency: float = 0.0):
        self.id, self.names, self.types, self.frequency = recipe_id, names, types, frequency
        self.struct = struct.Struct(">" + "".join(FORMATS[t] for t in types))
        self.widths = [WIDTH.get(t, 1) for t in types]

    def encode(self, values: list) -> bytes:
        """U: the recipe id and its values (a vector type as one sequence)."""
        flat = []
        for v, w in zip(values, self.widths):
            if w == 1:
                flat.append(v)
            else:
                flat.extend(v)
        return encode(Type.DATA_PACKAGE, struct.pack(">B", self.id) + self.struct.pack(*flat))

    def decode(self, payload: bytes) -> dict[str, object]:
        """U's values by name (after the recipe id); PacketLengthError for a package of another size, NonFinite for a
        NaN or infinity in a DOUBLE."""
        if len(payload) != 1 + self.struct.size:
            raise PacketLengthError(f"U recipe {self.id}: {len(payload)} B, expected {1 + self.struct.size}")
        flat = self.struct.unpack_from(payload, 1)
        out, i = {}, 0
        for name, t, w in zip(self.names, self.types, self.widths):
            v = flat[i] if w == 1 else tuple(flat[i:i + w])
            i += w
            if t in ("DOUBLE", "VECTOR3D", "VECTOR6D") and not all(math.isfinite(x) for x in (v if w > 1 else (v,))):
                raise NonFiniteValueError(f"U recipe {self.id}: {name} = {v}")
            out[name] = v
        return out


def recipe_id_of(payload: bytes) -> int:
    if length(payload, PacketLengthError) < 1:
        raise PacketLengthError("U: no recipe id")
    return payload[0]
