"""The one UDP helper every endpoint uses: binding a non-blocking datagram socket, and draining it.

``drain`` yields ``(data, addr)`` for each datagram waiting, without blocking, up to ``limit``; a socket
error (e.g. an ICMP port-unreachable surfaced as ECONNREFUSED) ends the drain and is counted in ``errors``.
"""

from __future__ import annotations

import socket
from collections import Counter
from collections.abc import Iterator


def open_udp(host: str, port: int, *, rcvbuf: int | None = None) -> socket.socket:
    """A non-blocking UDP socket bound to (host, port); raises OSError if it cannot bind."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        if rcvbuf:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        sock.bind((host, port))
    except OSError:
        sock.close()
        raise
    sock.setblocking(False)
    return sock


def drain(sock: socket.socket, buf: bytearray, errors: Counter, limit: int | None = None) -> Iterator[tuple[bytes, tuple]]:
    """Each datagram waiting on ``sock`` (at most ``limit``), read into ``buf``, as (bytes, source address)."""
    n_read = 0
    while limit is None or n_read < limit:
        try:
            n, addr = sock.recvfrom_into(buf)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as e:
            errors[f"socket_error_{e.errno}"] += 1
            return
        n_read += 1
        yield bytes(buf[:n]), addr
