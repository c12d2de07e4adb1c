"""Seeded in-process runs end as they did on the 0.1 main: same outcome, same tick count.

tests/data/seeded_runs.json was written by ``gac run --link sim --task T --law L --seed S --no-gain-channel`` on
the main before the layers refactor (every shipped task, both laws, seeds 0-2).
"""

import json
from pathlib import Path

import pytest

from gac_runtime.control.task import load_task
from gac_runtime.runtime import Runtime, load_run_config, make_robot

WANT = json.loads((Path(__file__).parent / "data" / "seeded_runs.json").read_text())


@pytest.mark.slow
@pytest.mark.parametrize("key", sorted(WANT))
def test_seeded_run_keeps_its_outcome_and_tick_count(key):
    task, law, seed = key.split("/")
    cfg = load_run_config(task=task, overrides={"link.kind": "sim", "controller.law": law, "link.sim.seed": int(seed),
                                                "gain_channel.enabled": False})
    t = load_task(task)
    s = Runtime(cfg, make_robot(cfg, t), t).run()
    assert (str(s.stop_reason), s.ticks) == (WANT[key]["stop_reason"], WANT[key]["ticks"])
