"""Shipped tasks load, their goals and randomized starts are reachable, the success test means what it says."""

import numpy as np
import pytest
import yaml

from gac_runtime.core import geometry as G
from gac_runtime.common.config import ConfigError
from gac_runtime.control.task import load_task, shipped_tasks

SHIPPED = ["case1", "case2", "case3", "default", "hw_case1", "hw_case2"]
PAPER = ["paper_train", "paper_default", "paper_case1", "paper_case2", "paper_case3", "paper_hw_default", "paper_hw_case1",
         "paper_hw_case2", "paper_tilt@0", "paper_tilt@135", "paper_tilt@-135", "paper_tilt@90"]


def test_the_required_tasks_are_shipped():
    assert set(SHIPPED) <= set(shipped_tasks())


@pytest.mark.parametrize("name", SHIPPED + PAPER)
def test_goal_and_starts_are_reachable(name, kin, robot):
    task = load_task(name)
    q_goal = kin.inverse(task.g_d, robot.q_home)
    assert kin.within_limits(q_goal, margin=np.deg2rad(10))
    rng = np.random.default_rng(0)
    for _ in range(20):
        kin.inverse(task.sample_start(rng), q_goal)


@pytest.mark.parametrize("name", SHIPPED + PAPER)
def test_goal_lies_on_the_hole_axis_below_the_bottom(name):
    task = load_task(name)
    depth, lateral = task.insertion(task.g_d)
    assert depth == pytest.approx(0.040) and lateral == pytest.approx(0.0, abs=1e-12)
    # the peg points into the hole at the goal: tool z = -hole z
    assert np.allclose(task.g_d[:3, 2], -task.hole_pose[:3, 2])


def test_tilted_tasks_are_the_default_rotated_about_the_hole_origin():
    d, c1 = load_task("default"), load_task("case1")
    assert np.allclose(d.hole_pose[:3, 3], c1.hole_pose[:3, 3])
    R_l = c1.hole_pose[:3, :3] @ d.hole_pose[:3, :3].T
    assert G.rotation_angle(R_l) == pytest.approx(np.pi / 6)
    # same relative start distribution: the start relative to the goal does not depend on the hole pose
    s_d = G.se3_inverse(d.g_d) @ d.sample_start(np.random.default_rng(5))
    s_c = G.se3_inverse(c1.g_d) @ c1.sample_start(np.random.default_rng(5))
    assert np.allclose(s_d, s_c)


def test_success_test(kin):
    task = load_task("default")
    g = task.hole_pose @ G.make_pose(G.exp_so3([0, np.pi, 0]), [0.0005, 0.0, -0.017])
    assert task.inserted(g)
    g_shallow = task.hole_pose @ G.make_pose(G.exp_so3([0, np.pi, 0]), [0.0, 0.0, -0.015])
    assert not task.inserted(g_shallow)
    g_off = task.hole_pose @ G.make_pose(G.exp_so3([0, np.pi, 0]), [0.0012, 0.0, -0.019])
    assert not task.inserted(g_off)


def test_user_task_file_by_path(tmp_path):
    d = yaml.safe_load(open(load_task("default").source).read())
    d["name"] = "mine"
    d["hole"]["pose"]["rpy_deg"] = [45.0, 0.0, 0.0]
    p = tmp_path / "mine.yaml"
    p.write_text(yaml.safe_dump(d))
    t = load_task(p)
    assert t.name == "mine" and t.source == str(p)
    assert G.rotation_angle(t.hole_pose[:3, :3]) == pytest.approx(np.pi / 4)


def test_bad_task_file_names_the_key(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: x\nhole: {pose: {position: [0, 0]}}\ngoal: {}\nstart: {offset: {}}\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: hole.pose.position: expected a list of 3 numbers, got a list of 2"):
        load_task(p)


# the paper code's scene files (GIC_Learning_public, gic_env/utils/cases_handler.py): hole body at xd, rotated Rt,
# its entrance 40 mm up the body's z; its world frame is this base frame (the arm at the origin, J2 330 mm up, the same
# LR Mate 200iD/7L links). Its tool point is 0.240 m beyond the flange (chain_peg_fanuc.xml: link 6 at x 0.55, the
# end_effector site at 0.79 in the zero pose), this model's 0.099 m: each hole sits the difference further out along
# its axis, so that the arm reaches each goal with the paper's J1-J5
PAPER_TOOL_M = 0.240
PAPER_XD = {"paper_default": ((0.60, 0.012, 0.05), np.eye(3)),
            "paper_case1": ((0.65, 0.1, 0.08), np.array([[1, 0, 0], [0, 0.8660254, -0.5], [0, 0.5, 0.8660254]])),
            "paper_case2": ((0.75, 0.0, 0.15), np.array([[0.8660254, 0, -0.5], [0, 1, 0], [0.5, 0, 0.8660254]])),
            "paper_case3": ((1.05, 0.0, 0.35), np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]]))}


@pytest.mark.parametrize("name", sorted(PAPER_XD))
def test_paper_cases_sit_where_the_papers_scene_files_put_them(name, robot, kin):
    xd, Rt = PAPER_XD[name]
    task = load_task(name)
    assert np.allclose(task.hole_pose[:3, :3], Rt, atol=1e-6)
    shift = PAPER_TOOL_M - robot.flange_T_tool[2][3]
    assert shift == pytest.approx(0.141)
    assert np.allclose(task.g_d[:3, 3], np.asarray(xd) + shift * Rt[:, 2], atol=1e-5)  # the paper's p_d, moved out
    # clear of the wrist singularity (J5 = 0) at the goal, as the paper's arm: in place, case 2's J5 is -6.8 deg
    assert abs(np.rad2deg(kin.inverse(task.g_d, robot.q_home)[4])) > 10.0
    assert task.hole_geometry.block_side == pytest.approx(0.8)  # the paper's plate: a start beside the hole lands on it
    c = task.cfg
    assert c.start.position_noise_m[:2] == (0.04, 0.04) and c.start.rpy_noise_deg == (12.0, 12.0, 12.0)
    assert c.time_limit_s == (12.0 if name == "paper_case3" else 10.0) and c.stuck.max_speed_m_s == 0.0


def test_paper_training_and_hardware_set_ups_differ_from_the_tests_where_the_paper_does():
    train, hw = load_task("paper_train"), load_task("paper_hw_case2")
    assert np.allclose(train.hole_pose, load_task("paper_default").hole_pose)
    assert train.cfg.start.rpy_noise_deg == (15.0, 15.0, 15.0) and train.cfg.time_limit_s == 15.0
    assert train.cfg.stuck.max_speed_m_s == pytest.approx(1e-5 / 0.002)  # 1e-5 m per 2 ms step
    assert hw.hole_geometry.clearance == pytest.approx(5e-5) and hw.cfg.time_limit_s == 60.0
    assert G.rotation_angle(hw.hole_pose[:3, :3]) == pytest.approx(np.radians(22.5))
    assert load_task("hw_case1").hole_geometry.clearance == pytest.approx(5e-4)  # the admittance study's, kept


def test_tilt_on_the_circle_points_the_hole_at_its_centre():
    for deg in (-135.0, -37.5, 0.0, 90.0, 135.0):
        t = load_task(f"paper_tilt@{deg:g}")
        z = t.hole_pose[:3, 2]
        assert t.name == f"paper_tilt@{deg:g}"
        # the paper's circle (hole body 0.6 m from (0.65, 0, 0.65), entrance 40 mm up its axis), moved out as the
        # Table I holes: entrance 0.56 - 0.141 m from the centre, the axis pointing at it
        assert np.allclose(t.hole_pose[:3, 3] + (0.56 - (PAPER_TOOL_M - 0.099)) * z, [0.65, 0.0, 0.65])
        assert z @ [0.0, 0.0, 1.0] == pytest.approx(np.cos(np.radians(deg)))


@pytest.mark.parametrize("bad, says", [("default@30", "has a fixed pose"), ("paper_tilt@north", "a tilt in degrees"),
                                       ("nosuch@30", "unknown task")])
def test_a_bad_tilted_name_says_what_is_accepted(bad, says):
    from gac_runtime.common.errors import GacError

    with pytest.raises(GacError, match=says):
        load_task(bad)


def test_hole_pose_error_moves_the_given_goal_within_its_bounds_and_only_it():
    from dataclasses import replace

    from gac_runtime.control.task import PoseErrorConfig, Task

    base = load_task("paper_default")
    assert base.given_goal(np.random.default_rng(0)) is base.g_d  # no error: the true goal itself
    cfg = replace(base.cfg, hole=replace(base.cfg.hole, pose_error=PoseErrorConfig((0.001, 0.002, 0.0), (0.0, 0.0, 1.0))))
    task = Task(cfg)
    draws = [task.given_goal(np.random.default_rng([3, i, 2])) for i in range(50)]
    for g in draws:  # in the true hole's frame: the displacement within +-1 / +-2 mm, the yaw within 1 deg
        E = G.se3_inverse(task.hole_pose) @ g @ G.se3_inverse(cfg.goal.matrix())
        assert abs(E[0, 3]) <= 0.001 and abs(E[1, 3]) <= 0.002 and E[2, 3] == pytest.approx(0.0)
        assert G.rotation_angle(E[:3, :3]) <= np.radians(1.0) + 1e-12
    spread = np.ptp([g[:3, 3] for g in draws], axis=0)
    assert spread[0] > 0.0015 and spread[1] > 0.003  # it is drawn, not fixed
    assert np.allclose(task.given_goal(np.random.default_rng([3, 7, 2])), draws[7])  # seeded
    assert np.allclose(task.g_d, base.g_d)  # the true goal (success test, emulator) does not move
    from gac_runtime.common.errors import ConfigValueError

    with pytest.raises(ConfigValueError, match="must be >= 0"):
        PoseErrorConfig((-0.001, 0.0, 0.0))


def test_a_recording_is_judged_against_the_hole_it_ran_with():
    """A recording's meta carries the hole pose of its run: a task file moved since (as the paper's holes were) or a
    tilted task named by its base file still gives the run's depth and lateral offset."""
    from gac_runtime.control.task import recorded_task

    now = load_task("paper_case2")
    before = now.hole_pose.copy()
    before[:3, 3] -= 0.141 * before[:3, 2]  # where paper_case2's hole stood before the move
    g = before @ G.make_pose(G.exp_so3([0, np.pi, 0]), [0.0002, 0.0, -0.018])  # the peg 18 mm in that hole
    meta = {"task": "paper_case2", "task_source": now.source, "hole_pose": before.tolist()}
    assert recorded_task(meta).insertion(g) == pytest.approx((0.018, 0.0002))
    assert recorded_task({k: v for k, v in meta.items() if k != "hole_pose"}).insertion(g)[0] == pytest.approx(0.159)
    tilt = load_task("paper_tilt@30")
    assert np.allclose(recorded_task({"task": "paper_tilt@30", "task_source": tilt.source}).hole_pose, tilt.hole_pose)
