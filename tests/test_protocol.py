"""The gac protocol codec: golden bytes (v1, v2, v3), round trips, typed rejections, CRC, fuzzing."""

import dataclasses
import math
import re
import struct
import zlib

import numpy as np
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


def v2(v1_packet: bytes, version: int = 2) -> bytes:
    """The same packet in version 2 (or 3): the version field, then the CRC-32 (zlib) of every byte before it."""
    body = v1_packet[:4] + struct.pack(">I", version) + v1_packet[8:]
    return body + struct.pack(">I", zlib.crc32(body))


def v3(v1_packet: bytes) -> bytes:
    return v2(v1_packet, 3)


GOLDEN_TORQUE_COMMAND_V3 = v3(bytes.fromhex("00000005" "00000003" "00000007" "00000000"  # TORQUE_COMMAND, seq 7, no flags
                                            + F64[0.1] + F64[-0.2] + F64[0.0] + F64[0.0] + F64[0.0] + F64[1.5]))


GOLDEN_BUSY = bytes.fromhex("00000004" "00000002") + struct.pack(">I", zlib.crc32(bytes.fromhex("00000004" "00000002")))


def golden_status_packet(version=P.VERSION):
    return P.Status(42, 347192, P.StatusBits.READY | P.StatusBits.IN_MOTION | P.StatusBits.COMMAND_RECEIVED,
                    P.ErrorCode.NONE, 2, 1, (0.1, 0, 0, 0, 0, 0), (1.0, 0, 0, 0, 0, 0), (0, 0, -4.905, 0, 0, 0), version)


def test_sizes_match_the_documented_layout():
    assert P.SIZES == {P.PacketType.START: 8, P.PacketType.STATUS: 180, P.PacketType.COMMAND: 64, P.PacketType.STOP: 8,
                       P.PacketType.BUSY: 8, P.PacketType.TORQUE_COMMAND: 64}
    assert len(GOLDEN_STATUS) == 180 and len(GOLDEN_COMMAND) == 64
    assert P.size(P.PacketType.STATUS) == 184 and P.size(P.PacketType.COMMAND) == 68 and P.size(P.PacketType.START, 1) == 8


def test_golden_encodings_versions_3_2_and_1():
    assert P.VERSION == 3
    assert P.encode_start() == v3(GOLDEN_START) and P.encode_stop() == v3(GOLDEN_STOP)
    assert P.encode_command(7, (0.1, -0.2, 0, 0, 0, 1.5), P.CommandFlags.LAST) == v3(GOLDEN_COMMAND)
    assert P.encode_status(golden_status_packet()) == v3(GOLDEN_STATUS)
    assert P.encode_busy() == v3(GOLDEN_BUSY[:8])
    assert P.encode_torque_command(7, (0.1, -0.2, 0, 0, 0, 1.5)) == GOLDEN_TORQUE_COMMAND_V3
    buf = P.command_buffer()
    P.pack_command_into(buf, 7, (0.1, -0.2, 0, 0, 0, 1.5), int(P.CommandFlags.LAST))
    assert bytes(buf) == v3(GOLDEN_COMMAND)
    P.pack_command_into(buf, 7, (0.1, -0.2, 0, 0, 0, 1.5), ptype=P.PacketType.TORQUE_COMMAND)
    assert bytes(buf) == GOLDEN_TORQUE_COMMAND_V3
    packer = P.CommandPacker()  # the links' hot path: the same bytes
    assert bytes(packer.pack(7, np.array((0.1, -0.2, 0, 0, 0, 1.5)), int(P.CommandFlags.LAST))) == v3(GOLDEN_COMMAND)
    assert bytes(packer.pack(7, (0.1, -0.2, 0, 0, 0, 1.5), 0, int(P.PacketType.TORQUE_COMMAND))) == GOLDEN_TORQUE_COMMAND_V3
    assert bytes(P.CommandPacker(1).pack(7, (0.1, -0.2, 0, 0, 0, 1.5), int(P.CommandFlags.LAST))) == GOLDEN_COMMAND
    rng = np.random.default_rng(3)
    for version in P.VERSIONS:
        packer, ref = P.CommandPacker(version), P.command_buffer(version)
        for _ in range(200):
            seq, qdot, flags = int(rng.integers(0, 1 << 40)), rng.normal(scale=3.0, size=6), int(rng.integers(0, 2))
            P.pack_command_into(ref, seq, qdot, flags, version)
            assert bytes(packer.pack(seq, qdot, flags)) == bytes(ref)
    # version 2 is still spoken, byte for byte as before
    assert P.encode_start(2) == v2(GOLDEN_START) and P.encode_busy(2) == GOLDEN_BUSY
    assert P.encode_command(7, (0.1, -0.2, 0, 0, 0, 1.5), P.CommandFlags.LAST, version=2) == v2(GOLDEN_COMMAND)
    assert P.encode_status(golden_status_packet(2)) == v2(GOLDEN_STATUS)
    # version 1 is still spoken, byte for byte as before
    assert P.encode_start(1) == GOLDEN_START and P.encode_stop(1) == GOLDEN_STOP
    assert P.encode_command(7, (0.1, -0.2, 0, 0, 0, 1.5), P.CommandFlags.LAST, version=1) == GOLDEN_COMMAND
    assert P.encode_status(golden_status_packet(1)) == GOLDEN_STATUS


def test_golden_decodings_versions_3_2_and_1():
    assert P.decode(GOLDEN_TORQUE_COMMAND_V3) == P.TorqueCommand(7, P.CommandFlags(0), (0.1, -0.2, 0.0, 0.0, 0.0, 1.5), 3)
    for version, wrap in ((3, v3), (2, v2), (1, lambda b: b)):
        assert P.decode(wrap(GOLDEN_START)) == P.Start(version)
        assert P.decode(wrap(GOLDEN_STOP)) == P.Stop(version)
        assert P.decode(wrap(GOLDEN_COMMAND)) == P.Command(7, P.CommandFlags.LAST, (0.1, -0.2, 0.0, 0.0, 0.0, 1.5), version)
        s = P.decode(wrap(GOLDEN_STATUS))
        assert s == golden_status_packet(version)
        assert s.bits & P.StatusBits.COMMAND_RECEIVED and not s.bits.stopped
    assert P.decode(GOLDEN_BUSY) == P.Busy(2)


def test_a_torque_driven_arm_says_so_in_version_3_only():
    s = P.Status(1, 0, P.StatusBits.READY | P.StatusBits.TORQUE_DRIVEN, P.ErrorCode.NONE, 0, 0, (0,) * 6, (0,) * 6, (0,) * 6)
    assert P.decode(P.encode_status(s)).bits & P.StatusBits.TORQUE_DRIVEN
    old = P.decode(P.encode_status(dataclasses.replace(s, version=2)))
    assert old.bits == P.StatusBits.READY  # a v2 client never sees the bit it does not know
    with pytest.raises(P.VersionMismatchError, match="TORQUE_COMMAND: needs protocol version 3"):
        P.encode_torque_command(1, (0,) * 6, version=2)
    with pytest.raises(P.VersionMismatchError, match="TORQUE_COMMAND: protocol version 2"):
        P.decode(v2(GOLDEN_TORQUE_COMMAND_V3[:-4]))


def test_one_flipped_bit_anywhere_in_a_v2_packet_is_caught():
    """The bit flip of the 0.1 main (qdot[0]'s top exponent bit: 1.9e306 rad/s) now never reaches the robot."""
    for packet in (v2(GOLDEN_COMMAND), v2(GOLDEN_STATUS)):
        for bit in range(len(packet) * 8):
            data = bytearray(packet)
            data[bit // 8] ^= 1 << (bit % 8)
            assert isinstance(P.try_decode(bytes(data)), P.ProtocolError), bit
    flipped = bytearray(v2(GOLDEN_COMMAND))
    flipped[16] ^= 0x40  # qdot[0]'s exponent
    with pytest.raises(P.ChecksumError, match="COMMAND: CRC-32"):
        P.decode(bytes(flipped))


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
six = st.tuples(*[finite] * 6)


@given(st.integers(0, 2**32 - 1), six, st.booleans())
def test_command_round_trip(seq, qdot, last):
    flags = P.CommandFlags.LAST if last else P.CommandFlags(0)
    assert P.decode(P.encode_command(seq, qdot, flags)) == P.Command(seq, flags, qdot)
    assert P.decode(P.encode_command(seq, qdot, flags, version=1)) == P.Command(seq, flags, qdot, 1)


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
        (GOLDEN_COMMAND[:4] + b"\0\0\0\x04" + GOLDEN_COMMAND[8:], P.VersionMismatchError, "COMMAND: protocol version 4, expected one of (1, 2, 3)"),
        (GOLDEN_COMMAND[:4] + b"\0\0\0\x02" + GOLDEN_COMMAND[8:], P.PacketLengthError, "COMMAND: 64 B, expected 68 B (version 2)"),
        (GOLDEN_STATUS[:4] + b"\0\0\0\x00" + GOLDEN_STATUS[8:], P.VersionMismatchError, "STATUS: protocol version 0"),
        (GOLDEN_COMMAND[:16] + struct.pack(">d", math.nan) + GOLDEN_COMMAND[24:], P.NonFiniteValueError, "COMMAND.qdot"),
        (GOLDEN_STATUS[:-8] + struct.pack(">d", math.inf), P.NonFiniteValueError, "STATUS.wrench"),
        (GOLDEN_COMMAND[:12] + b"\0\0\0\x06" + GOLDEN_COMMAND[16:], P.FieldValueError, "COMMAND.flags: unknown bits"),
        (GOLDEN_STATUS[:20] + b"\0\0\0\x40" + GOLDEN_STATUS[24:], P.FieldValueError, "STATUS.bits: unknown bits"),
        (GOLDEN_STATUS[:24] + b"\0\0\0\x63" + GOLDEN_STATUS[28:], P.FieldValueError, "STATUS.error: unknown error code 99"),
    ],
)
def test_decoder_rejections_are_typed_and_named(data, error, words):
    with pytest.raises(error, match=re.escape(words)):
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
    assert isinstance(r, (P.ProtocolError, P.Start, P.Stop, P.Busy, P.Status, P.Command))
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
            assert P.encode_command(r.seq, r.qdot, r.flags, r.version) == bytes(data)
        elif isinstance(r, P.Status):
            assert P.encode_status(r) == bytes(data)


def test_try_decode_handles_non_bytes():
    assert isinstance(P.try_decode(None), P.ProtocolError)
    assert isinstance(P.try_decode(memoryview(GOLDEN_START)), P.Start)
    assert isinstance(P.try_decode(memoryview(v2(GOLDEN_START))), P.Start)


def test_status_bits_map_onto_the_neutral_robot_status_for_every_combination():
    """robot_status reads the bits with int arithmetic: the same answer as the Flag operators, for all 128 bit sets and
    every error code (the stop's cause in the order protective, watchdog, error)."""
    from gac_runtime.robots.base import StopCause
    from gac_runtime.transport.protocol import ErrorCode, StatusBits, robot_status

    cause = {ErrorCode.WATCHDOG: StopCause.WATCHDOG, ErrorCode.FORCE_LIMIT: StopCause.PROTECTIVE,
             ErrorCode.JOINT_LIMIT: StopCause.JOINT_LIMIT, ErrorCode.COMMAND_LIMIT: StopCause.ERROR}
    for v in range(128):
        bits = StatusBits(v)
        for err in ErrorCode:
            r = robot_status(bits, err)
            want = (StopCause.PROTECTIVE if bits & StatusBits.PROTECTIVE_STOP else StopCause.WATCHDOG
                    if bits & StatusBits.WATCHDOG_STOP else cause.get(err, StopCause.ERROR) if bits & StatusBits.ERROR
                    else StopCause.NONE)
            assert (r.ready, r.in_motion, r.stop, r.code, r.detail) == (
                bool(bits & StatusBits.READY), bool(bits & StatusBits.IN_MOTION), want, v, err.name)


def _same_state(got, ref):
    assert got is not None
    for f in ("seq", "time_s", "status", "received_ns", "wrench_source", "cmd_missed", "cmd_stale", "sensor_fault"):
        assert getattr(got, f) == getattr(ref, f), f
    for f in ("q", "qdot", "wrench"):
        np.testing.assert_array_equal(getattr(got, f), getattr(ref, f))
        assert getattr(got, f).dtype == np.float64 and getattr(got, f).shape == (6,)


@given(st.integers(0, 2**32 - 1), st.integers(0, 2**64 - 1), st.integers(0, 127), st.sampled_from(list(P.ErrorCode)), six,
       six, six, st.sampled_from([2, 3]))
def test_the_status_reader_gives_decode_and_robot_states_state(seq, t, bits, err, q, qdot, w, version):
    if version == 2:
        bits &= 63  # TORQUE_DRIVEN is version 3's
    data = P.encode_status(P.Status(seq, t, P.StatusBits(bits), err, 3, 4, q, qdot, w, version))
    _same_state(P.StatusReader().read(data, 17), P.robot_state(P.decode(data), 17))


@given(st.sampled_from([v3(GOLDEN_STATUS), v2(GOLDEN_STATUS), GOLDEN_STATUS, v3(GOLDEN_COMMAND), GOLDEN_BUSY]),
       st.lists(st.tuples(st.integers(0, 183), st.integers(0, 255)), max_size=8), st.booleans())
def test_the_status_reader_takes_what_decode_takes_and_nothing_else(packet, flips, reseal):
    data = bytearray(packet)
    for i, b in flips:
        if i < len(data):
            data[i] = b
    data = bytes(data)
    if reseal and len(data) > 8:  # a valid CRC over the changed bytes: the field checks must refuse what is wrong
        data = data[:-4] + struct.pack(">I", zlib.crc32(data[:-4]))
    r, got = P.try_decode(data), P.StatusReader().read(data, 0)
    if isinstance(r, P.Status) and r.version >= 2:
        _same_state(got, P.robot_state(r, 0))
    else:
        assert got is None  # decode names what is wrong (or it is another packet, or version 1's)


@pytest.mark.parametrize("data", [
    v3(GOLDEN_STATUS[:-8] + struct.pack(">d", math.inf)),  # CRC good, a value not finite
    v3(GOLDEN_STATUS[:-8] + struct.pack(">d", math.nan)),
    v2(GOLDEN_STATUS[:20] + b"\0\0\0\x40" + GOLDEN_STATUS[24:]),  # TORQUE_DRIVEN in version 2
    v3(GOLDEN_STATUS[:20] + b"\0\0\0\x80" + GOLDEN_STATUS[24:]),  # an unknown bit
    v3(GOLDEN_STATUS[:24] + b"\0\0\0\x63" + GOLDEN_STATUS[28:]),  # an unknown error code
    v3(GOLDEN_STATUS)[:-1] + b"\0",  # the CRC
    v3(GOLDEN_STATUS)[:-1],  # the length
    GOLDEN_STATUS,  # version 1: decode's
])
def test_the_status_reader_refuses_each_fault_decode_names(data):
    assert P.StatusReader().read(data, 0) is None
    assert isinstance(P.try_decode(data), P.ProtocolError) or P.decode(data).version == 1


def test_a_status_too_large_to_sum_is_still_read():
    data = v3(GOLDEN_STATUS[:-16] + struct.pack(">dd", 1e308, 1e308))  # finite values whose sum is not
    _same_state(P.StatusReader().read(data, 0), P.robot_state(P.decode(data), 0))
