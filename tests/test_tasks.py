"""Shipped tasks load, their goals and randomized starts are reachable, the success test means what it says."""

import numpy as np
import pytest
import yaml

from gac_runtime.core import geometry as G
from gac_runtime.common.config import ConfigError
from gac_runtime.control.task import load_task, shipped_tasks

SHIPPED = ["case1", "case2", "case3", "default", "hw_case1", "hw_case2"]


def test_the_required_tasks_are_shipped():
    assert set(SHIPPED) <= set(shipped_tasks())


@pytest.mark.parametrize("name", SHIPPED)
def test_goal_and_starts_are_reachable(name, kin, robot):
    task = load_task(name)
    q_goal = kin.inverse(task.g_d, robot.q_home)
    assert kin.within_limits(q_goal, margin=np.deg2rad(10))
    rng = np.random.default_rng(0)
    for _ in range(20):
        kin.inverse(task.sample_start(rng), q_goal)


@pytest.mark.parametrize("name", SHIPPED)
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
