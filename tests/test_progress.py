"""Progress in a log is whole lines (issue 25: tqdm wrote carriage returns into log files): ``progress`` log events;
on a terminal, tqdm."""

import io
from contextlib import contextmanager

from gac_runtime.common import progress as P
from gac_runtime.common.progress import PlainProgress, progress


@contextmanager
def events():
    """The progress module's own log events, whatever structlog's configuration (level, processors) at the time."""
    got = []

    class Log:
        def info(self, event, **kw):
            got.append({"event": event, **kw})

    old, P.log = P.log, Log()
    try:
        yield got
    finally:
        P.log = old


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_plain_progress_writes_a_line_each_tenth_and_every_few_seconds_without_carriage_returns():
    clock = Clock()
    with events() as lines:
        bar = PlainProgress(total=100, desc="collect default", unit="ep", every_s=5.0, clock=clock)
        for i in range(100):
            clock.t += 0.01
            bar.set_postfix(success=i + 1)
            bar.update(1)
        bar.close()
    assert len(lines) == 10  # one per tenth (1 s in all: the 5 s rule never fired); each a whole event, no \r
    assert {k: lines[0][k] for k in ("event", "job", "done", "total", "unit", "percent", "success")} == {
        "event": "progress", "job": "collect default", "done": 10, "total": 100, "unit": "ep", "percent": 10, "success": 10}
    assert (lines[-1]["done"], lines[-1]["percent"], lines[-1]["success"]) == (100, 100, 100)
    clock2 = Clock()
    with events() as slow_lines:
        slow = PlainProgress(total=1000, desc="x", every_s=5.0, clock=clock2)
        for _ in range(20):
            clock2.t += 6.0  # a slow job: a line every 5 s even within a tenth
            slow.update(1)
    assert len(slow_lines) == 20


def test_a_file_gets_plain_lines_a_terminal_tqdm_and_off_is_silent():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    assert isinstance(progress(total=3, file=io.StringIO()), PlainProgress)
    assert type(progress(total=3, file=Tty())).__name__ == "tqdm"
    off = io.StringIO()
    with progress(range(3), enabled=False, file=off) as bar:
        assert list(bar) == [0, 1, 2]
    assert off.getvalue() == ""
    with events() as got:
        assert list(progress(range(4), desc="train gcev", unit="epoch", file=io.StringIO())) == [0, 1, 2, 3]
    assert (got[-1]["job"], got[-1]["done"], got[-1]["percent"]) == ("train gcev", 4, 100)
