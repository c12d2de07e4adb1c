"""Progress in a log is whole lines (issue 25: tqdm wrote carriage returns into log files); on a terminal, tqdm."""

import io

from gac_runtime.common.progress import PlainProgress, progress


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_plain_progress_writes_a_line_each_tenth_and_every_few_seconds_without_carriage_returns():
    out, clock = io.StringIO(), Clock()
    bar = PlainProgress(total=100, desc="collect default", unit="ep", file=out, every_s=5.0, clock=clock)
    for i in range(100):
        clock.t += 0.01
        bar.set_postfix(success=i + 1)
        bar.update(1)
    bar.close()
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue() and len(lines) == 10  # one per tenth (1 s in all: the 5 s rule never fired)
    assert lines[0] == "collect default: 10/100 ep (10 %), success=10"
    assert lines[-1] == "collect default: 100/100 ep (100 %), success=100"
    out2, clock2 = io.StringIO(), Clock()
    slow = PlainProgress(total=1000, desc="x", file=out2, every_s=5.0, clock=clock2)
    for _ in range(20):
        clock2.t += 6.0  # a slow job: a line every 5 s even within a tenth
        slow.update(1)
    assert len(out2.getvalue().splitlines()) == 20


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
    it = io.StringIO()
    assert list(progress(range(4), desc="train gcev", unit="epoch", file=it)) == [0, 1, 2, 3]
    assert it.getvalue().splitlines()[-1] == "train gcev: 4/4 epoch (100 %)"
