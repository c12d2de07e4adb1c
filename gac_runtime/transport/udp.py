"""The one UDP helper every endpoint uses: binding a non-blocking datagram socket, waiting for it, and draining it.

``drain`` yields ``(data, addr)`` for each datagram waiting, without blocking, up to ``limit``; a socket
error (e.g. an ICMP port-unreachable surfaced as ECONNREFUSED) ends the drain and is counted in ``errors``.
"""

from __future__ import annotations

import errno
import select
import socket
import struct
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator

try:
    import fcntl
except ImportError:  # not a POSIX system: no receive stamps (ArrivalClock says 0)
    fcntl = None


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


_SIOCGSTAMPNS = 0x8907  # linux/sockios.h: the receive time of the last datagram read (struct timespec, CLOCK_REALTIME)
_TIMESPEC = struct.Struct("qq")


class ArrivalClock:
    """When the last datagram read from a socket reached it (the kernel's receive timestamp), on this process's
    ``time.perf_counter_ns`` clock; 0 where the kernel keeps none. The first ask turns the stamps on (datagrams
    queued before it carry none). One system call an ask: asked after the reply has left, it costs the reply nothing."""

    def __init__(self, sock: socket.socket):
        self._fd = sock.fileno()
        self._buf = bytearray(_TIMESPEC.size)
        self.available = fcntl is not None and sys.platform.startswith("linux")  # (the request number is Linux's)
        self.ask()  # turns the kernel's stamps on for this socket (ENOENT: nothing read yet)

    def ask(self) -> int:
        if not self.available:
            return 0
        try:
            fcntl.ioctl(self._fd, _SIOCGSTAMPNS, self._buf, True)
        except OSError as e:
            if e.errno != errno.ENOENT:  # ENOENT: no datagram read yet; anything else: no stamps on this socket
                self.available = False
            return 0
        sec, nsec = _TIMESPEC.unpack_from(self._buf)
        ago = time.time_ns() - (sec * 1_000_000_000 + nsec)
        return time.perf_counter_ns() - ago


def wait_readable(socks, timeout_s: float, spin_ns: int = 0) -> list:
    """The sockets readable within ``timeout_s``: polled without sleeping (zero-timeout select) for the first
    ``spin_ns``, then by sleeping in select(). Polling spares the kernel's wake-up of a sleeping process
    (docs/benchmarks.md); it only pays with a core to spare."""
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
          admit: Callable[[tuple], bool] | None = None, until_ns: int | None = None,
          clock_ns: Callable[[], int] = time.perf_counter_ns) -> Iterator[tuple[bytes, tuple]]:
    """Each datagram waiting on ``sock`` (at most ``limit``, and until ``until_ns`` on perf_counter_ns, looked at every
    16 reads on ``clock_ns``), read into ``buf``, as (bytes, source address).

    ``admit(addr)`` False: the datagram is read and dropped without being copied (a flood costs a read, no more).
    """
    n_read = 0
    recv = sock.recvfrom_into
    while limit is None or n_read < limit:
        if until_ns is not None and not n_read & 15 and n_read and clock_ns() > until_ns:
            errors["time_budget_spent"] += 1
            return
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
