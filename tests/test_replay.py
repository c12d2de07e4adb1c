"""The tick pipeline against the loop as it was: robot states recorded on the 0.1 main, same commands to 1e-12.

tests/data/replay/*.npz were recorded before the layers refactor (every shipped task, both laws, seed 3, the
in-process robot): each holds the states the runtime read and the command it sent for each. Here a robot that
replays those states drives today's ``Runtime``; every command must match, and so must the outcome.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from gac_runtime.robots.replay import ReplayRobot
from gac_runtime.runtime import Runtime, load_run_config

DATA = Path(__file__).parent / "data" / "replay"
OUTCOMES = json.loads((DATA / "outcomes.json").read_text())


@pytest.mark.parametrize("name", sorted(OUTCOMES))
def test_replayed_states_give_the_same_commands(name):
    task, law = name.rsplit("_", 1)
    rec = dict(np.load(DATA / f"{name}.npz"))
    cfg = load_run_config(task=task, overrides={"controller.law": law, "loop.pacing": "robot", "gain_channel.enabled": False})
    from gac_runtime.model.registry import get_robot

    robot = ReplayRobot(np.array(get_robot(cfg.robot.model).qdot_max) * cfg.controller.joint_speed_scale, rec)
    s = Runtime(cfg, robot).run()
    want = OUTCOMES[name]
    assert (str(s.stop_reason), s.ticks) == (want["stop_reason"], want["ticks"])
    assert len(robot.sent) == len(rec["cmd"])
    seqs = np.array([q for q, _ in robot.sent])
    cmds = np.array([c for _, c in robot.sent])
    np.testing.assert_array_equal(seqs, rec["cmd_seq"])
    np.testing.assert_allclose(cmds, rec["cmd"], rtol=0, atol=1e-12)
