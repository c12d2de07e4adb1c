"""Starting other `gac` processes: the command line of one, and a free UDP port to give it."""

from __future__ import annotations

import socket
import sys


def free_udp_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def free_loopback_host(port: int, tries: int = 200) -> str:
    """A loopback address (127.x.y.z) whose TCP ``port`` is free: for a robot that always listens on one port
    (FCI's 1337), one emulator an address."""
    import random

    for _ in range(tries):
        host = f"127.{random.randint(1, 250)}.{random.randint(1, 250)}.{random.randint(2, 250)}"
        with socket.socket() as s:
            try:
                s.bind((host, port))
                return host
            except OSError:
                continue
    raise OSError(f"no loopback address with TCP {port} free")


def gac_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "gac_runtime", *args]
