"""The one UDP helper every endpoint uses: binding a non-blocking datagram socket, waiting for it, and draining it.

``drain`` yields ``(data, addr)`` for each datagram waiting, without blocking, up to ``limit``; a socket
error (e.g. an ICMP port-unreachable surfaced as ECONNREFUSED) ends the drain and is counted in ``errors``.
"""

from __future__ import annotations

import select
import socket
import time
from collections import Counter
from collections.abc import Callable, Iterator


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


def wait_readable(socks, timeout_s: float, spin_ns: int = 0) -> list:
    """The sockets readable within ``timeout_s``: polled without sleeping (zero-timeout select) for the first
    ``spin_ns``, then by sleeping in select(). Polling spares the kernel's wake-up of a sleeping process (tens of us
    on a VM); it only pays with a core to spare."""
    if spin_ns > 0:
        end = time.perf_counter_ns() + spin_ns
        while True:
            r = select.select(socks, (), (), 0.0)[0]
            if r:
                return r
            if time.perf_counter_ns() >= end:
                break
    return select.select(socks, (), (), timeout_s)[0]


def drain(sock: socket.socket, buf: bytearray, errors: Counter, limit: int | None = None,
          admit: Callable[[tuple], bool] | None = None) -> Iterator[tuple[bytes, tuple]]:
    """Each datagram waiting on ``sock`` (at most ``limit``), read into ``buf``, as (bytes, source address).

    ``admit(addr)`` False: the datagram is read and dropped without being copied (a flood costs a read, no more).
    """
    n_read = 0
    recv = sock.recvfrom_into
    while limit is None or n_read < limit:
        try:
            n, addr = recv(buf)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as e:
            errors[f"socket_error_{e.errno}"] += 1
            return
        n_read += 1
        if admit is not None and not admit(addr):
            continue
        yield bytes(buf[:n]), addr
