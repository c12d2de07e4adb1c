import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gac_runtime.core.mapping import PAPER_MAPPING, ActionMapping

actions = st.tuples(*[st.floats(-1.0, 1.0)] * 6).map(np.array)


def test_paper_mapping_values():
    k = PAPER_MAPPING.gains(np.zeros(6))
    assert np.allclose(k, [10**2.5, 10**2.5, 100.0, 100.0, 100.0, 100.0])
    k = PAPER_MAPPING.gains(np.ones(6))
    assert np.allclose(k, [10**3.5, 10**3.5, 10**3.5, 10**2.6, 10**2.6, 10**2.6])
    k = PAPER_MAPPING.gains(-np.ones(6))
    assert np.allclose(k, [10**1.5, 10**1.5, 10**0.5, 10**1.4, 10**1.4, 10**1.4])
    assert np.allclose(PAPER_MAPPING.damping([100.0] * 6), [80.0] * 6)


@given(actions)
def test_inverse_round_trip(a):
    assert np.allclose(PAPER_MAPPING.action(PAPER_MAPPING.gains(a)), a, atol=1e-12)


def test_inverse_clips_only_when_asked():
    k = PAPER_MAPPING.gains(np.full(6, 1.5))
    assert np.allclose(PAPER_MAPPING.action(k), 1.5)
    assert np.allclose(PAPER_MAPPING.action(k, clip=True), 1.0)


def test_bounds_are_the_image_of_the_action_box():
    lo, hi = PAPER_MAPPING.bounds()
    assert np.allclose(lo, PAPER_MAPPING.gains(-np.ones(6)))
    assert np.allclose(hi, PAPER_MAPPING.gains(np.ones(6)))


@pytest.mark.parametrize(
    "kwargs, words",
    [({"scale": (1, 1, 1)}, "scale: expected 6"), ({"scale": (1, 1, 1, 1, 1, 0)}, "> 0"), ({"damping_factor": -1}, "damping_factor")],
)
def test_bad_mapping_raises(kwargs, words):
    from gac_runtime.common.errors import ConfigValueError

    with pytest.raises(ConfigValueError, match=words):
        ActionMapping(**kwargs)


def test_bad_action_and_gain_raise():
    with pytest.raises(ValueError, match="action: contains non-finite"):
        PAPER_MAPPING.gains([0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="gains: must be > 0"):
        PAPER_MAPPING.action([1, 1, 0, 1, 1, 1])


def test_a_phase_schedule_moves_on_when_its_end_condition_holds_and_stays_in_its_last_phase():
    from gac_runtime.control.gain_source import PhaseSchedule
    from gac_runtime.runtime import load_run_config

    cfg = load_run_config(task="default")
    s = PhaseSchedule(cfg.schedule, ActionMapping())
    assert len(s.phases) >= 2 and s.index == 0
    far = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])  # 10 mm off laterally: the approach goes on
    s.stiffness(far, 1.0)
    assert s.index == 0
    e_G = np.zeros(6)  # at the goal: every end condition on e_G holds
    s.stiffness(e_G, 100.0)
    assert s.index == len(s.phases) - 1
    s.stiffness(far, 101.0)  # the last phase has nothing to test: it stays
    assert s.index == len(s.phases) - 1
