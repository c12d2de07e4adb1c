"""Commands that miss their cycle over Stream Motion: the emulated J519's servo reference (interpolated behind the
newest sample, coasting past it, re-joined without a jump, filtered) and the runtime's word on a link that loses
too many (link_degraded)."""

import numpy as np
import pytest

from gac_runtime.common.config import ConfigValueError
from gac_runtime.emulator.stream_reference import StreamReference
from gac_runtime.runtime.config import LoopConfig

DT = 0.008


def servo_velocities(taken: list[bool], a: float = 5.0, delay: int = 2, filters=(4, 4)) -> tuple[np.ndarray, np.ndarray]:
    """A stream accelerating at ``a`` rad/s^2 sampled in the cycles marked taken: the servo's velocity per cycle (rad/s)
    and the stream's own."""
    ref = StreamReference(np.zeros(1), 0, delay, filters)
    prev = np.zeros(1)
    vs, path = [], []
    for k, ok in enumerate(taken):
        q = np.array([0.5 * a * ((k + 1) * DT) ** 2])
        if ok:
            ref.add(k, q)
        target = ref.step(k)
        vs.append((target - prev)[0] / DT)
        prev = target
        path.append(a * (k + 1) * DT)
    return np.array(vs), np.array(path)


def test_a_gap_shorter_than_the_delay_is_interpolated_not_coasted():
    """Two commands missed at 5 rad/s^2: the servo's velocity stays within one cycle's step of the unbroken stream's, its
    acceleration about the stream's (the old reference -- no delay, no filter -- asked 6x: 30 rad/s^2)."""
    full, _ = servo_velocities([True] * 60)
    gap, _ = servo_velocities([True] * 20 + [False] * 2 + [True] * 38)
    assert np.max(np.abs(gap - full)) < 5.0 * DT
    assert np.max(np.abs(np.diff(gap))) / DT <= 1.1 * 5.0


def test_a_long_gap_coasts_at_the_last_velocity_and_rejoins_without_a_jump():
    """Ten missed (80 ms): the servo coasts, never slower than before the gap, and re-joins the stream with at most 5x its
    acceleration (the old reference jumped: 66x, 330 rad/s^2); a link that loses this many stops (link_degraded)."""
    v, path = servo_velocities([True] * 20 + [False] * 10 + [True] * 40)
    assert np.all(v[20:30] >= v[19] - 1e-12)  # coasting, not stopping
    assert np.max(np.abs(np.diff(v))) / DT <= 5.0 * 5.0
    assert v[-1] == pytest.approx(path[-1 - 2 - 3], rel=0.01)  # back on the stream, behind by delay and filters


def test_the_reference_stands_still_before_the_first_sample_and_settles_after_the_last():
    ref = StreamReference(np.array([0.3]), 100, 2, (4, 4))
    for k in range(100, 110):
        assert ref.step(k)[0] == 0.3
    ref.add(110, np.array([0.31]))
    for k in range(110, 140):
        ref.step(k)
    assert ref.settled(140) and ref.step(140)[0] == pytest.approx(0.31)


@pytest.mark.parametrize("field,value", [("max_not_taken", 25), ("max_not_taken", -1), ("taken_window", 0)])
def test_the_link_degraded_bounds_are_checked(field, value):
    with pytest.raises(ConfigValueError, match=field):
        LoopConfig(**{field: value})


def test_the_not_taken_count_follows_the_window_as_commands_come_and_go():
    """The loop keeps the count of commands not taken as they enter and leave the window (no sum over it a tick)."""
    import collections

    from gac_runtime.common.timing import TickStats
    from gac_runtime.runtime.episode import Episode

    ep = Episode(TickStats(1), 5)
    seen = collections.deque(maxlen=5)
    for taken in np.random.default_rng(3).random(200) < 0.6:
        seen.append(bool(taken))
        assert ep.note_taken(bool(taken)) == sum(not t for t in seen)
