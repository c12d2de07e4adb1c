"""The gain-channel codec: sizes, round trips, HMAC, rejections, fuzz."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gac_runtime.transport import gain_protocol as GP
from gac_runtime.transport.protocol import FieldValueError, NonFiniteValueError, PacketLengthError, ProtocolError, VersionMismatchError


def test_sizes():
    assert GP.SIZES[GP.GainPacketType.GAIN] == 8 + 8 + 12 * 8 + 32
    assert GP.SIZES[GP.GainPacketType.SUBSCRIBE] == 8 + 4 + 8 + 4 + 32
    assert GP.SIZES[GP.GainPacketType.TELEMETRY] == 8 + 4 + 4 + 8 + 4 * 4 + 30 * 8 + 8 * 4


def test_gain_round_trip_and_hmac():
    data = GP.encode_gain(7, [1, 2, 3], [4, 5, 6], GP.GainFlags.DAMPING | GP.GainFlags.RECORD_START, kd=[1, 2, 3, 4, 5, 6], key=b"k")
    g = GP.decode(data, key=b"k")
    assert g == GP.Gain(7, GP.GainFlags.DAMPING | GP.GainFlags.RECORD_START, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (1.0, 2.0, 3.0, 4.0, 5.0, 6.0))
    with pytest.raises(GP.AuthError, match="GAIN: HMAC"):
        GP.decode(data, key=b"other")
    with pytest.raises(GP.AuthError):
        GP.decode(GP.encode_gain(7, [1, 2, 3], [4, 5, 6]), key=b"k")  # unsigned
    assert GP.decode(data) == g  # no key configured: the MAC is not checked
    tampered = bytearray(data)
    tampered[20] ^= 1
    with pytest.raises(GP.AuthError):
        GP.decode(bytes(tampered), key=b"k")


def test_telemetry_round_trip():
    t = GP.Telemetry(5, 6, 1.25, 3, "udp", 99, GP.TelemetryFlags.CLAMPED | GP.TelemetryFlags.RECORDING,
                     tuple(range(6)), (1.0, 2.0, 3.0), (4.0, 5.0, 6.0), tuple(range(10, 16)), (7.0, 8.0, 9.0),
                     (10.0, 11.0, 12.0), tuple(range(20, 26)), {n: i for i, n in enumerate(GP.COUNTER_NAMES)})
    back = GP.decode(GP.encode_telemetry(t))
    assert back == GP.Telemetry(5, 6, 1.25, 3, "udp", 99, t.flags, tuple(map(float, range(6))), t.kp, t.kr,
                                tuple(map(float, range(10, 16))), t.req_kp, t.req_kr, tuple(map(float, range(20, 26))), t.counters)


def test_rejections():
    good = GP.encode_gain(1, [1, 1, 1], [1, 1, 1])
    with pytest.raises(PacketLengthError, match="GAIN: 143 B"):
        GP.decode(good[:-1])
    with pytest.raises(VersionMismatchError, match="GAIN: protocol version 3"):
        GP.decode(good[:4] + b"\0\0\0\x03" + good[8:])
    with pytest.raises(FieldValueError, match="GAIN.flags"):
        GP.decode(good[:12] + b"\0\0\x01\0" + good[16:])
    with pytest.raises(NonFiniteValueError):
        GP.decode(good[:16] + b"\x7f\xf8" + b"\0" * 6 + good[24:])
    with pytest.raises(FieldValueError, match="SUBSCRIBE.rate_hz"):
        GP.decode(GP.encode_subscribe(1, 0.0))


@given(st.binary(max_size=400))
def test_fuzz(data):
    r = GP.try_decode(data, key=b"k")
    assert isinstance(r, (ProtocolError, GP.Gain, GP.Subscribe, GP.Telemetry))
