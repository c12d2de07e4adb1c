"""SIGINT / SIGTERM as a request to stop, for a block of code (the loop, an emulator's serve)."""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def stop_signals(request_stop: Callable[[int], None]) -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM call ``request_stop(signum)``; the previous handlers come back after.

    Off the main thread (where Python cannot install handlers) the block runs without them.
    """
    old = {}
    for s in (signal.SIGINT, signal.SIGTERM):
        try:
            old[s] = signal.signal(s, lambda signum, frame: request_stop(signum))
        except ValueError:
            pass
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
