"""Codec of the ATI Net F/T raw data transfer (RDT) protocol over UDP (default port 49152), big-endian.

  request  client -> sensor   8 B   u16 header 0x1234, u16 command, u32 sample_count (0: endless)
  record   sensor -> client  36 B   u32 rdt_sequence, u32 ft_sequence, u32 status, i32 Fx Fy Fz Tx Ty Tz (counts)

force = counts / counts_per_force, torque = counts / counts_per_torque (the box's configuration page says its
values; 1 000 000 each by default). A status other than 0 is a sensor fault.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

from gac_runtime.common.errors import ProtocolError
from gac_runtime.transport.datagram import length, try_decode

PORT = 49152
HEADER = 0x1234
COUNTS_DEFAULT = 1_000_000.0

_REQUEST = struct.Struct(">HHI")
_RECORD = struct.Struct(">III6i")
REQUEST_SIZE, RECORD_SIZE = _REQUEST.size, _RECORD.size
I32 = (-(1 << 31), (1 << 31) - 1)


class Command(enum.IntEnum):
    STOP = 0x0000
    START_REALTIME = 0x0002
    START_BUFFERED = 0x0003
    RESET_THRESHOLD_LATCH = 0x0041
    SET_SOFTWARE_BIAS = 0x0042


class RdtError(ProtocolError):
    """A datagram that is not an RDT request or record."""


@dataclass(frozen=True, slots=True)
class Request:
    command: Command
    sample_count: int = 0


@dataclass(frozen=True, slots=True)
class Record:
    rdt_sequence: int
    ft_sequence: int
    status: int
    counts: tuple[int, int, int, int, int, int]  # Fx Fy Fz Tx Ty Tz

    def wrench(self, counts_per_force: float = COUNTS_DEFAULT, counts_per_torque: float = COUNTS_DEFAULT) -> tuple[float, ...]:
        c = self.counts
        return (c[0] / counts_per_force, c[1] / counts_per_force, c[2] / counts_per_force,
                c[3] / counts_per_torque, c[4] / counts_per_torque, c[5] / counts_per_torque)


def encode_request(command: Command, sample_count: int = 0) -> bytes:
    return _REQUEST.pack(HEADER, int(command), sample_count & 0xFFFFFFFF)


def encode_record(r: Record) -> bytes:
    if len(r.counts) != 6 or not all(I32[0] <= c <= I32[1] for c in r.counts):
        raise RdtError(f"record counts: 6 values in i32, got {list(r.counts)}")
    return _RECORD.pack(r.rdt_sequence & 0xFFFFFFFF, r.ft_sequence & 0xFFFFFFFF, r.status & 0xFFFFFFFF, *r.counts)


def to_counts(wrench, counts_per_force: float = COUNTS_DEFAULT, counts_per_torque: float = COUNTS_DEFAULT) -> tuple[int, ...]:
    """A wrench [N x3, N m x3] in counts, saturated at the i32 range (as a sensor's converter saturates)."""
    out = []
    for i, w in enumerate(wrench):
        c = round(w * (counts_per_force if i < 3 else counts_per_torque))
        out.append(min(max(c, I32[0]), I32[1]))
    return tuple(out)


def _sized(data, want: int, what: str) -> None:
    n = length(data, RdtError)
    if n != want:
        raise RdtError(f"RDT {what}: {n} B, expected {want} B")


def decode_request(data) -> Request:
    _sized(data, REQUEST_SIZE, "request")
    header, command, count = _REQUEST.unpack_from(data, 0)
    if header != HEADER:
        raise RdtError(f"RDT request: header 0x{header:04x}, expected 0x{HEADER:04x}")
    try:
        return Request(Command(command), count)
    except ValueError:
        raise RdtError(f"RDT request: unknown command 0x{command:04x}") from None


def decode_record(data) -> Record:
    _sized(data, RECORD_SIZE, "record")
    f = _RECORD.unpack_from(data, 0)
    return Record(f[0], f[1], f[2], tuple(f[3:9]))


def try_decode_record(data) -> Record | ProtocolError:
    return try_decode(decode_record, data, error=RdtError)


def try_decode_request(data) -> Request | ProtocolError:
    return try_decode(decode_request, data, error=RdtError)
