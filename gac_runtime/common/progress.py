"""Progress of a long job: a tqdm bar on a terminal; elsewhere (a log file, a pipe) ``progress`` log events, whole
lines, no carriage returns."""

from __future__ import annotations

import sys
import time

from gac_runtime.common.log import get_logger

log = get_logger(__name__)


class PlainProgress:
    """tqdm's ``update`` / ``set_postfix`` / ``close`` / iteration, as ``progress`` log events: one every ``every_s``
    (and at each tenth of the total, and the end), for logs and pipes."""

    def __init__(self, iterable=None, total: int | None = None, desc: str = "", unit: str = "it", every_s: float = 5.0,
                 clock=time.monotonic):
        self.iterable = iterable
        self.total = total if total is not None else (len(iterable) if hasattr(iterable, "__len__") else None)
        self.desc, self.unit = desc, unit
        self.n = 0
        self.postfix: dict = {}
        self.every_s, self.clock = every_s, clock
        self._last_t = clock()
        self._last_tenth = 0
        self._last_n = 0  # the count the last line showed

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __iter__(self):
        for x in self.iterable:
            yield x
            self.update(1)

    def set_postfix(self, **kw) -> None:
        self.postfix = kw

    def update(self, n: int = 1) -> None:
        self.n += n
        tenth = int(10 * self.n / self.total) if self.total else 0
        now = self.clock()
        if now - self._last_t >= self.every_s or tenth > self._last_tenth:
            self._line()
            self._last_t, self._last_tenth = now, tenth

    def close(self) -> None:
        if self.n != self._last_n:  # where it ended, unless the last line said so already
            self._line()

    def _line(self) -> None:
        pct = {"percent": round(100 * self.n / self.total)} if self.total else {}
        log.info("progress", job=self.desc, done=self.n, total=self.total, unit=self.unit, **pct, **self.postfix)
        self._last_n = self.n


class _Off:
    def __init__(self, iterable=None):
        self.iterable = iterable

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass

    def __iter__(self):
        return iter(self.iterable)

    def update(self, n: int = 1) -> None:
        pass

    def set_postfix(self, **kw) -> None:
        pass

    def close(self) -> None:
        pass


def progress(iterable=None, *, total: int | None = None, desc: str = "", unit: str = "it", enabled: bool = True,
             file=None):
    """A progress display for ``iterable`` (or ``total`` updates): tqdm on ``file`` (stderr) when it is a terminal,
    ``progress`` log events otherwise, nothing when not ``enabled``."""
    file = file or sys.stderr
    if not enabled:
        return _Off(iterable)
    if getattr(file, "isatty", lambda: False)():
        from tqdm import tqdm

        return tqdm(iterable, total=total, desc=desc, unit=unit, file=file)
    return PlainProgress(iterable, total=total, desc=desc, unit=unit)
