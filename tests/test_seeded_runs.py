"""Seeded in-process runs end as they did on the 0.1 main: same outcome; and with the tick count they have now.

tests/data/seeded_runs.json was written by ``gac run --link sim --task T --law L --seed S --no-gain-channel`` on
the main before the layers refactor (every shipped task, both laws, seeds 0-2); the refactor kept every outcome
and tick count. The joint limiter (every command within the arm's acceleration and jerk limits, from rest)
then lengthened each run by its start-up ramp, 2-5 ticks, and changed no outcome:
tests/data/seeded_runs_limited.json holds the tick counts since.
"""

import json
from pathlib import Path

import pytest

from gac_runtime.control.task import load_task
from gac_runtime.runtime import Runtime, load_run_config, make_robot

WANT_01 = json.loads((Path(__file__).parent / "data" / "seeded_runs.json").read_text())
WANT = json.loads((Path(__file__).parent / "data" / "seeded_runs_limited.json").read_text())


@pytest.mark.slow
@pytest.mark.parametrize("key", sorted(WANT))
def test_seeded_run_keeps_its_outcome_and_tick_count(key):
    task, law, seed = key.split("/")
    cfg = load_run_config(task=task, overrides={"link.kind": "sim", "controller.law": law, "link.sim.seed": int(seed),
                                                "gain_channel.enabled": False})
    t = load_task(task)
    s = Runtime(cfg, make_robot(cfg, t), t).run()
    assert str(s.stop_reason) == WANT_01[key]["stop_reason"]
    assert (str(s.stop_reason), s.ticks) == (WANT[key]["stop_reason"], WANT[key]["ticks"])
    assert 0 <= s.ticks - WANT_01[key]["ticks"] <= 5 or s.stop_reason != "success"
