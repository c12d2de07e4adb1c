"""What every codec of this layer shares for the bytes it receives: a length, and decoding that never raises."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from gac_runtime.common.errors import ProtocolError

T = TypeVar("T")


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
