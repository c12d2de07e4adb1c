"""What every codec of this layer shares for the bytes it receives: the errors a datagram can have, a length, and
decoding that never raises."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from gac_runtime.common.errors import ProtocolError

T = TypeVar("T")


class PacketLengthError(ProtocolError):
    """A datagram of a size its type does not have."""


class UnknownPacketTypeError(ProtocolError):
    """A type field this codec does not know (or one that does not travel in this direction)."""


class VersionMismatchError(ProtocolError):
    """A version this codec does not speak."""


class NonFiniteValueError(ProtocolError):
    """A NaN or an infinity in a number field."""


class FieldValueError(ProtocolError):
    """A field outside its range (a flag, an enum, a count)."""


class ChecksumError(ProtocolError):
    """A packet whose checksum does not match its bytes (corrupted on the way)."""


def length(data, error: type[ProtocolError] = ProtocolError) -> int:
    """len(data), or ``error`` for something that is not bytes."""
    try:
        return len(data)
    except TypeError:
        raise error(f"expected bytes, got {type(data).__name__}") from None


def try_decode(decode: Callable[..., T], data, *args, error: type[ProtocolError] = ProtocolError) -> T | ProtocolError:
    """``decode(data, *args)``, or the error it raised, returned: nothing received may raise out of a receive path."""
    try:
        return decode(data, *args)
    except ProtocolError as e:
        return e
    except Exception as e:  # noqa: BLE001 - a decoder bug on hostile bytes is still a bad packet, counted
        return error(f"undecodable datagram: {type(e).__name__}: {e}")
