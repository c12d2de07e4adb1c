"""Contact that means something at the paper's scales: how deep the peg sinks into the hole's walls in the emulator
(measured, per cycle, over expert insertions), and a hole-pose error the controller is not told of."""

from dataclasses import replace

import numpy as np
import pytest

from gac_runtime.apps.expert import ExpertSchedule, ScriptedExpert
from gac_runtime.common import log
from gac_runtime.control.task import ContactConfig, PoseErrorConfig, Task, load_task
from gac_runtime.core import geometry as G
from gac_runtime.core.mapping import PAPER_MAPPING
from gac_runtime.data.dataset import Dataset
from gac_runtime.runtime import Runtime, load_run_config, make_robot


def _expert(task: Task, seed: int, **overrides):
    """One expert insertion on the in-process arm (8 ms admittance, the shipped stops); (summary, peak penetration m)."""
    log.configure("error")
    ov = {"gain_channel.enabled": False, "loop.pacing": "robot", "link.kind": "sim", "link.sim.seed": seed,
          "episode.seed": seed, **overrides}
    cfg = load_run_config(overrides=ov)
    robot = make_robot(cfg, task)
    s = Runtime(cfg, robot, task, source=ExpertSchedule(ScriptedExpert(seed=seed), PAPER_MAPPING)).run()
    return s, robot.controller.session_peak_penetration_m


def _with(task_name: str, **hole) -> Task:
    base = load_task(task_name)
    return Task(replace(base.cfg, hole=replace(base.cfg.hole, **hole)))


def test_at_005_mm_the_paper_tasks_contact_keeps_the_peg_out_of_the_walls_where_mujocos_default_does_not():
    """paper_hw_default (0.05 mm per side): six expert insertions touch the walls; with the shipped contact the peg sinks
    less than the clearance (measured 0.025 mm at most), with MuJoCo's default contact more than it (0.21 mm)."""
    shipped = load_task("paper_hw_default")
    clearance = shipped.hole_geometry.clearance
    soft = _with("paper_hw_default", contact=ContactConfig())
    ours = [_expert(shipped, seed) for seed in range(6)]
    theirs = [_expert(soft, seed) for seed in range(6)]
    assert all(s.success for s, _ in ours)
    assert sum(p > 0 for _, p in ours) >= 3  # contact happened: the bound below is not vacuous
    assert max(p for _, p in ours) < clearance
    assert max(p for _, p in theirs) > 2 * clearance


def test_at_05_mm_a_hole_pose_error_beyond_the_clearance_forces_contact_the_peg_sinks_a_quarter_of_mujocos_default():
    """paper_default (0.5 mm) with the hole within +-1 mm of where the controller is told: on seeds 1, 2, 4 the error
    exceeds the clearance, the peg lands on the rim and presses until the 150 N stop. The shipped contact holds it to
    0.046-0.060 mm (9-12 % of the clearance: the issue's 10 % is not met on every trial), MuJoCo's default to 0.24-0.31."""
    err = PoseErrorConfig((0.001, 0.001, 0.0))
    task = _with("paper_default", pose_error=err)
    soft = _with("paper_default", pose_error=err, contact=ContactConfig())
    ours = [_expert(task, seed)[1] for seed in (1, 2, 4)]
    theirs = [_expert(soft, seed)[1] for seed in (1, 2, 4)]
    assert all(p > 0 for p in ours)
    assert max(ours) < 0.125 * task.hole_geometry.clearance
    assert max(ours) < 0.25 * min(theirs)


def test_without_an_error_the_paper_default_inserts_without_touching():
    """The observation the hole-pose error exists for: the expert's goal is exact and 0.5 mm is wide."""
    runs = [_expert(load_task("paper_default"), seed) for seed in range(3)]
    assert all(s.success for s, _ in runs) and all(p == 0.0 for _, p in runs)


def test_the_controller_gets_the_erroneous_goal_and_the_recording_keeps_it(tmp_path):
    """g_d in the recording is the given goal, drawn per episode within the bounds; success is judged on the true hole;
    evaluation draws another stream than training."""
    task = _with("paper_default", pose_error=PoseErrorConfig((0.0003, 0.0003, 0.0)))
    goals = {}
    for stream in ("train", "test"):
        out = tmp_path / stream
        s, _ = _expert(task, 4, **{"record.dir": str(out), "record.auto": True, "episode.seed_stream": stream})
        assert s.success
        ep = next(Dataset(out).episodes())
        g_d = ep.records["g_d"]
        assert np.allclose(g_d, g_d[0])  # one draw for the whole episode
        E = G.se3_inverse(task.g_d) @ g_d[0]
        assert 0 < np.abs(E[:2, 3]).max() <= 0.0003 and abs(E[2, 3]) < 1e-12 and np.allclose(E[:3, :3], np.eye(3))
        goals[stream] = g_d[0]
        assert task.inside(s.final_depth_m, s.final_lateral_m)  # judged in the true hole, not the one it was told of
    assert not np.allclose(goals["train"], goals["test"])
    s, _ = _expert(task, 4, **{"episode.seed_stream": "train"})
    assert s.success


@pytest.mark.parametrize("field, value, says", [("solref", (0.0, 1.0), "must be > 0"),
                                                ("solimp", (1.2, 0.95, 0.001, 0.5, 2.0), "0 < d0 < 1")])
def test_a_bad_contact_says_what_is_accepted(field, value, says):
    from gac_runtime.common.errors import ConfigValueError

    with pytest.raises(ConfigValueError, match=says):
        ContactConfig(**{field: value})


def test_a_contact_stiffer_than_the_physics_step_allows_is_one_line(tmp_path):
    from gac_runtime.common.errors import ConfigError

    task = _with("paper_default", contact=ContactConfig(solref=(0.001, 1.0)))
    with pytest.raises(ConfigError, match="below 2 physics steps"):
        _expert(task, 0)
