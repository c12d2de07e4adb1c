"""Starting other `gac` processes: the command line of one, and a free UDP port to give it."""

from __future__ import annotations

import socket
import sys


def free_udp_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def gac_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "gac_runtime", *args]
