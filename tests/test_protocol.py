"""The FANUC-style protocol codec: golden bytes, round trips, typed rejections, fuzzing."""

import math
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gac_runtime.transport import protocol as P

# Golden vectors, written out field by field from docs/protocol.md (not produced by the encoder).
F64 = {0.0: "0000000000000000", 0.1: "3fb999999999999a", -0.2: "bfc999999999999a", 1.5: "3ff8000000000000",
       -4.905: "c0139eb851eb851f", 1.0: "3ff0000000000000"}
GOLDEN_START = bytes.fromhex("00000000" "00000001")
GOLDEN_STOP = bytes.fromhex("00000003" "00000001")
GOLDEN_COMMAND = bytes.fromhex(
    "00000002" "00000001"  # type COMMAND, version 1
    "00000007"  # seq 7
    "00000001"  # flags: LAST
    + F64[0.1] + F64[-0.2] + F64[0.0] + F64[0.0] + F64[0.0] + F64[1.5]
)
GOLDEN_STATUS = bytes.fromhex(
    "00000001" "00000001"  # type STATUS, version 1
    "0000002a"  # seq 42
    "0000000000054c38"  # time_us 347192
    "00000023"  # bits READY | IN_MOTION | COMMAND_RECEIVED
    "00000000"  # error NONE
    "00000002" "00000001"  # cmd_missed 2, cmd_stale 1
    + F64[0.1] + F64[0.0] * 5  # q
    + F64[1.0] + F64[0.0] * 5  # qdot
    + F64[0.0] * 2 + F64[-4.905] + F64[0.0] * 3  # wrench
)


def golden_status_packet():
    return P.Status(42, 347192, P.StatusBits.READY | P.StatusBits.IN_MOTION | P.StatusBits.COMMAND_RECEIVED,
                    P.ErrorCode.NONE, 2, 1, (0.1, 0, 0, 0, 0, 0), (1.0, 0, 0, 0, 0, 0), (0, 0, -4.905, 0, 0, 0))


def test_sizes_match_the_documented_layout():
    assert P.SIZES == {P.PacketType.START: 8, P.PacketType.STATUS: 180, P.PacketType.COMMAND: 64, P.PacketType.STOP: 8}
    assert len(GOLDEN_STATUS) == 180 and len(GOLDEN_COMMAND) == 64


def test_golden_encodings():
    assert P.encode_start() == GOLDEN_START
    assert P.encode_stop() == GOLDEN_STOP
    assert P.encode_command(7, (0.1, -0.2, 0, 0, 0, 1.5), P.CommandFlags.LAST) == GOLDEN_COMMAND
    assert P.encode_status(golden_status_packet()) == GOLDEN_STATUS


def test_golden_decodings():
    assert P.decode(GOLDEN_START) == P.Start()
    assert P.decode(GOLDEN_STOP) == P.Stop()
    c = P.decode(GOLDEN_COMMAND)
    assert c == P.Command(7, P.CommandFlags.LAST, (0.1, -0.2, 0.0, 0.0, 0.0, 1.5))
    s = P.decode(GOLDEN_STATUS)
    assert s == golden_status_packet()
    assert s.bits & P.StatusBits.COMMAND_RECEIVED and not s.bits.stopped


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
six = st.tuples(*[finite] * 6)


@given(st.integers(0, 2**32 - 1), six, st.booleans())
def test_command_round_trip(seq, qdot, last):
    flags = P.CommandFlags.LAST if last else P.CommandFlags(0)
    assert P.decode(P.encode_command(seq, qdot, flags)) == P.Command(seq, flags, qdot)


@given(st.integers(0, 2**32 - 1), st.integers(0, 2**64 - 1), st.integers(0, 63), st.sampled_from(list(P.ErrorCode)), six, six, six)
def test_status_round_trip(seq, t, bits, err, q, qdot, w):
    s = P.Status(seq, t, P.StatusBits(bits), err, 3, 4, q, qdot, w)
    assert P.decode(P.encode_status(s)) == s


@pytest.mark.parametrize(
    "data, error, words",
    [
        (b"", P.PacketLengthError, "shorter than the 8 B header"),
        (GOLDEN_COMMAND[:-1], P.PacketLengthError, "COMMAND: 63 B, expected 64 B"),
        (GOLDEN_STATUS + b"\0", P.PacketLengthError, "STATUS: 181 B, expected 180 B"),
        (b"\0\0\0\x09" + GOLDEN_START[4:], P.UnknownPacketTypeError, "unknown packet type 9"),
        (GOLDEN_COMMAND[:4] + b"\0\0\0\x02" + GOLDEN_COMMAND[8:], P.VersionMismatchError, "COMMAND: protocol version 2, expected 1"),
        (GOLDEN_STATUS[:4] + b"\0\0\0\x00" + GOLDEN_STATUS[8:], P.VersionMismatchError, "STATUS: protocol version 0"),
        (GOLDEN_COMMAND[:16] + struct.pack(">d", math.nan) + GOLDEN_COMMAND[24:], P.NonFiniteValueError, "COMMAND.qdot"),
        (GOLDEN_STATUS[:-8] + struct.pack(">d", math.inf), P.NonFiniteValueError, "STATUS.wrench"),
        (GOLDEN_COMMAND[:12] + b"\0\0\0\x06" + GOLDEN_COMMAND[16:], P.FieldValueError, "COMMAND.flags: unknown bits"),
        (GOLDEN_STATUS[:20] + b"\0\0\0\x40" + GOLDEN_STATUS[24:], P.FieldValueError, "STATUS.bits: unknown bits"),
        (GOLDEN_STATUS[:24] + b"\0\0\0\x63" + GOLDEN_STATUS[28:], P.FieldValueError, "STATUS.error: unknown error code 99"),
    ],
)
def test_decoder_rejections_are_typed_and_named(data, error, words):
    with pytest.raises(error, match=words.replace("(", r"\(").replace(".", r"\.")):
        P.decode(data)
    assert isinstance(P.try_decode(data), error)


def test_encoder_refuses_bad_values():
    with pytest.raises(P.NonFiniteValueError, match="COMMAND.qdot"):
        P.encode_command(1, [0, 0, math.nan, 0, 0, 0])
    with pytest.raises(P.FieldValueError, match="COMMAND.qdot: expected 6"):
        P.encode_command(1, [0, 0])
    with pytest.raises(P.FieldValueError, match="COMMAND.seq"):
        P.encode_command(-1, [0] * 6)


@given(st.binary(max_size=400))
def test_fuzz_random_bytes_never_raise_anything_else(data):
    r = P.try_decode(data)
    assert isinstance(r, (P.ProtocolError, P.Start, P.Stop, P.Status, P.Command))
    try:
        P.decode(data)
    except P.ProtocolError:
        pass


@given(st.sampled_from([GOLDEN_START, GOLDEN_STOP, GOLDEN_COMMAND, GOLDEN_STATUS]), st.lists(st.tuples(st.integers(0, 179), st.integers(0, 255)), max_size=8))
def test_fuzz_mutated_valid_packets(packet, flips):
    data = bytearray(packet)
    for i, b in flips:
        if i < len(data):
            data[i] = b
    r = P.try_decode(bytes(data))
    if not isinstance(r, P.ProtocolError):
        # whatever decodes is a well-formed packet: it re-encodes to the same bytes
        if isinstance(r, P.Command):
            assert P.encode_command(r.seq, r.qdot, r.flags) == bytes(data)
        elif isinstance(r, P.Status):
            assert P.encode_status(r) == bytes(data)


def test_try_decode_handles_non_bytes():
    assert isinstance(P.try_decode(None), P.ProtocolError)
    assert isinstance(P.try_decode(memoryview(GOLDEN_START)), P.Start)
