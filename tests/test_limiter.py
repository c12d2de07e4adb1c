"""The joint limiter: every command stream it lets out keeps every axis inside its velocity, acceleration and jerk
limits, from rest to rest, whatever the law asks; and it leaves commands that need no shaping alone."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gac_runtime.core.limits import JointLimiter, JointLimits, StreamCheck
from gac_runtime.robots import LRMATE200ID7L


def stream(limiter, targets, settle=5000):
    out = [limiter(t) for t in targets]
    n = 0
    while not limiter.at_rest and n < settle:
        out.append(limiter(np.zeros(len(limiter.V))))
        n += 1
    out.append(np.zeros(len(limiter.V)))  # the last command: zero, right after at_rest
    return np.array(out), n


def ratios(v, limits, dt):
    a = np.diff(np.vstack([np.zeros(v.shape[1]), v]), axis=0) / dt
    j = np.diff(np.vstack([np.zeros(v.shape[1]), a]), axis=0) / dt
    return (np.max(np.abs(v) / limits.velocity), np.max(np.abs(a) / limits.acceleration), np.max(np.abs(j) / limits.jerk))


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**31), dt=st.sampled_from([0.008, 0.004, 0.002]), hold=st.integers(1, 40),
       wild=st.floats(0.0, 3.0))
def test_any_target_stream_stays_within_velocity_acceleration_and_jerk(seed, dt, hold, wild):
    rng = np.random.default_rng(seed)
    V = rng.uniform(0.5, 9, 6)
    limits = JointLimits(tuple(V), tuple(V * rng.uniform(2, 20, 6)), tuple(V * rng.uniform(2, 20, 6) * rng.uniform(5, 60, 6)))
    lim = JointLimiter(limits, dt)
    targets, t = [], np.zeros(6)
    for k in range(400):
        if k % hold == 0:
            t = rng.uniform(-1, 1, 6) * V * wild * (rng.random(6) < 0.8)
            if rng.random() < 0.05:
                t[int(rng.integers(0, 6))] = np.nan  # a non-finite desire is a stop, not a step
        targets.append(t.copy())
    v, n = stream(lim, targets)
    r = ratios(v, limits, dt)
    assert max(r) <= 1.0, r
    assert lim.at_rest and n < 5000
    check = StreamCheck(limits, dt)  # what a controller would say of the same stream
    assert all(check.feed(x) is None for x in v)


def test_a_step_from_rest_is_ramped_and_direction_is_kept():
    limits = LRMATE200ID7L.joint_limits(0.5)
    lim = JointLimiter(limits, 0.008)
    want = np.array([0.55, -0.3, 0.2, 0.0, 0.1, 0.0])  # what the law asked on its first tick (0.1 main: sent at once)
    first = lim(want)
    assert np.all(np.abs(first) < np.abs(want) + 1e-12) and lim.limited
    cos = first @ want / (np.linalg.norm(first) * np.linalg.norm(want))
    assert cos > 1 - 1e-9  # from rest, the whole command is scaled: direction kept
    for _ in range(200):
        v = lim(want)
    np.testing.assert_allclose(v, want, rtol=1e-9)  # and it gets there
    assert not lim.limited


def test_small_steady_commands_pass_unchanged():
    lim = JointLimiter(LRMATE200ID7L.joint_limits(0.5), 0.008)
    v = np.array([0.01, 0.0, -0.01, 0.0, 0.0, 0.0])
    for _ in range(50):
        out = lim(v)
    np.testing.assert_allclose(out, v, rtol=0, atol=1e-15)


def test_a_position_stream_missing_samples_keeps_its_derivatives_when_checked_by_samples():
    """J519 checks positions: a command lost on the way leaves a gap in a smooth stream, not a step (issue 10)."""
    dt = 0.008
    limits = LRMATE200ID7L.joint_limits(1.0)
    lim = JointLimiter(limits.scaled(0.5, 0.5, 0.5), dt)
    q, qs = np.zeros(6), [np.zeros(6)]
    for _ in range(120):  # a limited stream accelerating towards 0.3 rad/s on every axis
        q = q + lim(np.full(6, 0.3)) * dt
        qs.append(q)
    full, gappy, naive = (StreamCheck(limits, dt, spacing=s) for s in ("samples", "samples", "interval"))
    for k in range(1, len(qs)):
        full.feed((qs[k] - qs[k - 1]) / dt)
    last = 0
    for k in range(1, len(qs)):
        if k % 7 == 3:  # every 7th command missed its cycle
            continue
        gap = k - last
        for chk in (gappy, naive):
            chk.feed((qs[k] - qs[last]) / (gap * dt), gap)
        last = k
    assert full.peak["jerk"] <= 0.5 + 1e-6 and full.peak["acceleration"] <= 0.5 + 1e-6
    assert gappy.peak["acceleration"] <= full.peak["acceleration"] + 1e-6
    assert gappy.peak["jerk"] <= 1.0  # within the tables: no false alarm for a lost command
    assert naive.peak["jerk"] > 1.0  # derivatives over mixed spacings taken as uniform ones: a false alarm
    with pytest.raises(ValueError, match="spacing"):
        StreamCheck(limits, dt, spacing="midpoints")


@settings(max_examples=120, deadline=None)
@given(seed=st.integers(0, 2**31), over=st.lists(st.floats(1.05, 8.0), min_size=2, max_size=6, unique=True),
       fast=st.booleans())
def test_a_request_beyond_the_limits_on_several_axes_is_scaled_uniformly_never_clipped_per_axis(seed, over, fast):
    """Issue 30: each axis clipped on its own bends the tool off the line the law asked for ([2 V1, 0.5 V2] must
    become [V1, 0.25 V2], not [V1, 0.5 V2]). Several axes over their limits in different ratios, on both paths."""
    rng = np.random.default_rng(seed)
    V = rng.uniform(0.3, 6, 6)
    limits = JointLimits(tuple(V), tuple(V * rng.uniform(3, 20, 6)), tuple(V * rng.uniform(3, 20, 6) * rng.uniform(5, 60, 6)))
    lim = JointLimiter(limits, 0.008)
    lim.fast = fast
    want = np.zeros(6)
    axes = rng.permutation(6)[: len(over)]
    signs = rng.choice([-1.0, 1.0], 6)
    want[axes] = signs[axes] * np.asarray(over) * lim.V[axes]  # each over the limiter's target speed by its own ratio
    inside = [i for i in range(6) if i not in axes]
    want[inside] = signs[inside] * rng.uniform(0.0, 0.9, len(inside)) * lim.V[inside]
    # A >= 3 V/s and J >= 0.75 A/s: the slowest ramp to the target takes V/A + A/J <= 1.7 s (208 ticks); 400 are 3.2 s
    vs = np.array([lim(want) for _ in range(400)])
    v, norms = vs[-1], np.linalg.norm(vs, axis=1)
    moving = norms > 0
    cos = vs[moving] @ want / (norms[moving] * np.linalg.norm(want))
    # on the line asked for on every tick, the ramp included: the per-axis velocity guard bends it by at most
    # 4.3e-6 (1 - cos, 3000 random cases); an axis clipped on its own by 1.8e-2 (issue 30's example)
    assert (1 - cos < 1e-4).all(), (np.flatnonzero(moving)[np.argmax(1 - cos)], want)
    expected = want * np.min(lim.V / np.abs(want))  # one scale for every axis: the largest that fits
    np.testing.assert_allclose(v, expected, rtol=1e-9, atol=1e-12)
    assert lim.limited


@pytest.mark.parametrize("fast", [True, False])
def test_issue_30s_example_two_v1_and_half_v2_becomes_v1_and_a_quarter_v2(fast):
    lim = JointLimiter(LRMATE200ID7L.joint_limits(0.5), 0.008)
    lim.fast = fast
    V = lim.V
    want = np.array([2 * V[0], 0.5 * V[1], 0, 0, 0, 0])
    for _ in range(500):
        v = lim(want)
    np.testing.assert_allclose(v, [V[0], 0.25 * V[1], 0, 0, 0, 0], rtol=1e-9, atol=1e-12)
