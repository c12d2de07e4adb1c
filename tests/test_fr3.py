"""The Franka Research 3 (issue 26, items 1-2): its description, a redundant arm's null space in both laws, Lemma 1 in
free space, and the insertion on the in-process arm in velocity and torque mode."""

import numpy as np
import pytest

from gac_runtime.core import geometry as G
from gac_runtime.core.limits import DlsParams, dls_inverse_apply
from gac_runtime.core.redundancy import NullSpace, NullSpaceParams
from gac_runtime.model.fr3 import FR3
from gac_runtime.model.kinematics import Kinematics

from conftest import gac, gac_here


@pytest.fixture(scope="module")
def kin():
    return Kinematics(FR3)


def configs(rng, n):
    lo, hi, _ = FR3.limits()
    return rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo), size=(n, 7))


def test_the_description_is_frankas_published_fr3():
    """Franka's "Limits for Franka Research 3": 7 joints, 87/12 N m, 1000 N m/s, 10 rad/s^2, 5000 rad/s^3; the robot
    compensates gravity in torque mode (tau_J_d is without gravity)."""
    assert FR3.dof == 7 and FR3.joint_names[0] == "fr3_joint1"
    assert FR3.qdot_max == (2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26)
    assert FR3.torque.tau_max == (87.0,) * 4 + (12.0,) * 3 and FR3.torque.tau_rate_max == (1000.0,) * 7
    assert FR3.qddot_max == (10.0,) * 7 and FR3.qdddot_max == (5000.0,) * 7 and FR3.torque.gravity_compensated
    assert FR3.q_min[3] == -3.0421 and FR3.q_max[5] == 4.5169


def test_gac_model_prints_the_fr3_and_refuses_a_wrong_joint_count(capsys):
    r = gac_here("model", "--robot", "fr3")
    assert r.returncode == 0 and "fr3: 7 joints" in r.stdout and "(gravity compensated by the robot)" in r.stdout
    assert "0.45" in r.stdout and "torque limits (N m) = [87. 87. 87. 87. 12. 12. 12.]" in r.stdout
    r = gac_here("model", "--robot", "fr3", "--q", "0", "0", "0", "0", "0", "0")
    assert r.returncode == 2 and "--q: fr3 has 7 joints, got 6 angles" in r.stderr and "Traceback" not in r.stderr


def test_a_link_whose_wire_carries_six_joints_refuses_the_fr3_in_one_line(tmp_path):
    r = gac_here("run", "--robot", "fr3", "--link", "stream-motion", "--ft", "rdt", "--no-gain-channel")
    assert r.returncode == 2 and "fr3 has 7 joints; link stream-motion carries 6; links for it: franka, sim" in r.stderr
    r = gac_here("emulator", "--robot", "fr3", "--duration", "1")
    assert r.returncode == 2 and "--robot fr3: fr3 has 7 joints; link gac carries 6" in r.stderr
    assert "Traceback" not in r.stderr


def test_dls_on_a_6x7_jacobian_is_the_minimum_norm_solution(kin, rng):
    for q in configs(rng, 20):
        kin.update(q)
        J = kin.jacobian_body()
        V = rng.normal(size=6)
        qdot, s_min, damped = dls_inverse_apply(J, V, DlsParams(sigma_threshold=1e-6))
        assert not damped
        np.testing.assert_allclose(qdot, np.linalg.pinv(J) @ V, atol=1e-10)
        np.testing.assert_allclose(J @ qdot, V, atol=1e-10)


def test_the_posture_velocity_moves_the_elbow_and_leaves_the_tool_where_it_is(kin):
    """qdot = N k_v (q_0 - q): integrated for 3 s from a start 0.3 rad of self-motion away from q_0, the posture error
    falls by 95 % while the tool moves by less than 0.1 mm and 1 mrad (the velocity limits scale the posture part
    only: J qdot stays the task's at every step)."""
    dt, q_0 = 0.001, np.array(FR3.q_home)
    kin.update(q_0)
    n = np.linalg.svd(kin.jacobian_body())[2][-1]  # the self-motion direction at home
    q = q_0 + 0.3 * n
    for _ in range(50):  # onto the same tool pose exactly: a few Newton steps along the task
        kin.update(q)
        q = q + np.linalg.pinv(kin.jacobian_body()) @ G.log_se3(G.se3_inverse(kin.pose()) @ kin.forward(q_0))
    g_0 = kin.forward(q)
    ns = NullSpace(7, np.array(FR3.qdot_max) * 0.5, NullSpaceParams(velocity_gain=1.0))
    ns.reset(q_0)
    err_0 = np.linalg.norm(q - q_0)
    for _ in range(3000):
        kin.update(q)
        J = kin.jacobian_body()
        qdot = ns.velocity(J, q, np.zeros(7))
        assert np.abs(J @ qdot).max() < 1e-9 and (np.abs(qdot) <= ns.qdot_max + 1e-12).all()
        q = q + dt * qdot
    g = kin.forward(q)
    assert np.linalg.norm(q - q_0) < 0.05 * err_0
    assert np.linalg.norm(g[:3, 3] - g_0[:3, 3]) < 1e-4 and G.rotation_angle(g_0[:3, :3].T @ g[:3, :3]) < 1e-3
    # a task velocity near the limits leaves the posture part little room: it is shrunk, the task kept whole
    task = np.linalg.pinv(J) @ np.r_[0.3, 0.0, 0.0, 0.0, 0.0, 0.0]
    task *= 0.99 * np.min(ns.qdot_max / np.abs(task))
    out = ns.velocity(J, q + 0.3 * n, task)
    assert (np.abs(out) <= ns.qdot_max + 1e-12).all() and np.abs(out - task).max() > 0
    np.testing.assert_allclose(J @ out, J @ task, atol=1e-9)


def test_the_posture_torque_exerts_no_wrench_at_the_tool(kin, rng):
    """N^T tau_0 with N^T = I - J^T (J^T)^+: the task-space force it stands for, (J^T)^+ tau, is zero."""
    ns = NullSpace(7, FR3.qdot_max, NullSpaceParams(stiffness=10.0))
    for q in configs(rng, 20):
        kin.update(q)
        J = kin.jacobian_body()
        ns.reset(q + rng.normal(scale=0.2, size=7))
        tau = ns.torque(J, q, rng.normal(size=7))
        assert np.linalg.norm(tau) > 1e-3
        np.testing.assert_allclose(np.linalg.pinv(J.T) @ tau, np.zeros(6), atol=1e-9)
    assert ns.d == pytest.approx(2.0 * np.sqrt(10.0))


def test_a_null_space_needs_more_than_six_joints():
    with pytest.raises(ValueError, match="more than 6 joints"):
        NullSpace(6, np.ones(6))


@pytest.mark.parametrize("law, invariant", [("gac", True), ("cac", False)])
def test_lemma_1_on_the_fr3_in_free_space(law, invariant):
    """gac freespace on the FR3 (its velocity servos, the posture held in the null space): the geometric law's e_G is
    the same with the task tilted 30 deg about the goal, within the LR Mate's 1e-3; the Cartesian law's is not."""
    from dataclasses import replace

    from gac_runtime.apps.freespace import DemoConfig, run_demo
    from gac_runtime.common import resources
    from gac_runtime.common.config import load_with

    cfg = load_with(resources.config_path("freespace.yaml"), DemoConfig, [])
    cfg = replace(cfg, robot=replace(cfg.robot, model="fr3"), controller=replace(cfg.controller, law=law))
    res = run_demo(cfg)
    assert res.task.converged and res.transformed.converged
    assert (res.max_gcev_difference < 1e-3) is invariant, res.max_gcev_difference


@pytest.mark.parametrize("law", ["gac", "cac", "gic", "cic"])
def test_every_law_inserts_on_the_in_process_fr3(law):
    """The default hole on the in-process FR3 with the shipped phase schedule: admittance at 8 ms through the joint-
    velocity servos, the torque laws at 2 ms with the robot compensating gravity (no G(q) from the law); every command
    within the FR3's limits (87/12 N m and 1000 N m/s in torque mode): the emulated arm's checks never tripped."""
    from gac_runtime.control.task import load_task
    from gac_runtime.runtime import Runtime, load_run_config, make_robot
    from gac_runtime.runtime.config import torque_overrides

    ov = {"robot.model": "fr3", "controller.law": law, "gain_channel.enabled": False, "loop.pacing": "robot",
          "link.kind": "sim"}
    if law in ("gic", "cic"):
        ov.update(torque_overrides())
    cfg = load_run_config(None, ov, task="default")
    task = load_task(cfg.task)
    robot = make_robot(cfg, task)
    rt = Runtime(cfg, robot, task, keep_trajectory=True)
    s = rt.run()
    assert s.success, s.message
    assert rt.trajectory["q"].shape[1] == 7
    assert robot.controller.counters.limit_violations == 0  # velocity and acceleration, or torque and its rate


def test_the_expert_drives_the_fr3_over_the_gain_channel():
    """The gain channel on a 7-joint arm: the runtime waits for its first gains publishing telemetry (its twist and
    wrench fields 6 long whatever the joint count; a traceback in `gac collect` on the FR3 before), and the scripted
    expert, answering that telemetry over UDP from a thread as `gac expert` does, brings GIC at 1 kHz to insert."""
    import threading

    from gac_runtime.apps.expert import ScriptedExpert, run_expert
    from gac_runtime.control.task import load_task
    from gac_runtime.core.mapping import ActionMapping
    from gac_runtime.runtime import Runtime, load_run_config, make_robot
    from gac_runtime.runtime.config import torque_overrides
    from gac_runtime.transport.gain_client import GainClient

    cfg = load_run_config(None, {**torque_overrides(0.001), "robot.model": "fr3", "controller.law": "gic",
                                 "loop.pacing": "robot", "gain_channel.port": 0,
                                 "gain_channel.wait_for_first_gain_s": 10.0}, task="default")
    task = load_task(cfg.task)
    rt = Runtime(cfg, make_robot(cfg, task), task)
    client, stop = GainClient("127.0.0.1", rt.open_gain_channel().address[1]), threading.Event()
    expert = threading.Thread(target=run_expert, args=(client, ScriptedExpert(seed=3), ActionMapping()),
                              kwargs={"stop": stop}, daemon=True)
    expert.start()
    try:
        s = rt.run()
    finally:
        stop.set()
        expert.join(5)
        client.close()
        rt.close()
    assert s.success, s.message
    assert rt.arbiter.source == "udp" and s.gain_channel["accepted"] > 100


@pytest.mark.slow
@pytest.mark.long(30)
def test_gac_reproduce_fr3_runs_table_ones_protocol_on_the_fr3_at_1_khz(tmp_path):
    """`gac reproduce fr3`, tiny (4 demonstrations per law, 2 trials per cell, the default hole only): the expert's data
    collected on the FR3 at 1 kHz, the four policies, no paper's number in any cell and the table saying why; a task
    that is not the table's refused in one line before any work."""
    import json

    r = gac_here("reproduce", "fr3", "--tasks", "paper_case1,case1", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "--tasks: case1; table fr3's tasks are paper_default, paper_case1" in r.stderr
    assert not (tmp_path / "x").exists()
    r = gac("reproduce", "fr3", "--scale", "0.011", "--epochs", "3", "--tasks", "paper_default", "--out", str(tmp_path),
            timeout=600)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "fr3.json").read_text())
    assert s["robot"] == "fr3" and s["torque_period_s"] == 0.001 and s["tasks"] == ["paper_default"]
    assert set(s["cells"]) == {"GIC+GCEV", "CIC+CEV", "GIC+CEV", "CIC+GCEV"}
    assert all(c["paper"] is None for row in s["cells"].values() for c in row.values())
    stage = s["stages"]["collect_gic"]
    assert stage["episodes"] == 4 and stage["samples"] / stage["episodes"] > 1500  # ~2.5 s at 1 kHz (500 Hz: half)
    assert s["results"]["GIC+GCEV"]["paper_default"]["successes"] >= 1
    md = (tmp_path / "fr3.md").read_text()
    assert md.startswith("Table I's protocol on the Franka FR3 (the paper has no such table)") and "/ —" in md
    assert "Franka FR3 (7 joints" in md and (tmp_path / "runtime.yaml").read_text().count("model: fr3") == 1
    # the same arm by name on the commands a user runs by hand: collect (a torque law; a velocity law refused in one
    # line before anything starts), and eval on the table's own checkpoint (its period kept in it; another is noted)
    r = gac_here("collect", "--robot", "fr3", "--law", "gac", "--episodes", "1", "--out", str(tmp_path / "v"))
    assert r.returncode == 2 and "torque law" in r.stderr and "Traceback" not in r.stderr and not (tmp_path / "v").exists()
    r = gac("collect", "--robot", "fr3", "--law", "gic", "--period", "0.001", "--episodes", "1", "--workers", "1", "--out",
            str(tmp_path / "d"), timeout=300)  # the shipped config, which names the LR Mate
    assert r.returncode == 0, r.stderr
    from gac_runtime.data.dataset import episode_files, read_episode

    (ep,) = [read_episode(p) for p in episode_files(tmp_path / "d")]
    assert ep.meta["robot"] == "fr3" and ep.records["q"].shape[1] == 7 and len(ep.records) > 1500
    from gac_runtime.learning.policy import load_checkpoint

    ck = load_checkpoint(tmp_path / "gic_gcev.pt")  # the checkpoint keeps the arm and period of its demonstrations
    assert ck.meta["robot"] == "fr3" and ck.meta["period_s"] == 0.001
    r = gac_here("eval", "--policy", str(tmp_path / "gic_gcev.pt"), "--robot", "fr3", "--tasks", "default", "--trials",
                 "1", "--workers", "1", "--summary-json", str(tmp_path / "e.json"), "--plot", str(tmp_path / "e.png"))
    assert r.returncode == 0, r.stderr
    e = json.loads((tmp_path / "e.json").read_text())
    # the trial's own runtime ran the FR3, at the period the policy was trained at (no --period given)
    assert e["robot"] == "fr3" and e["details"][0]["robot"] == "fr3" and e["details"][0]["period_s"] == 0.001
    assert "eval_period_differs_from_training" not in r.stderr
    r = gac_here("eval", "--policy", str(tmp_path / "gic_gcev.pt"), "--tasks", "default", "--trials", "1", "--workers",
                 "1", "--period", "0.002", "--summary-json", str(tmp_path / "e2.json"), "--plot", str(tmp_path / "e2.png"))
    assert r.returncode == 0 and "eval_period_differs_from_training" in r.stderr
    assert "eval_arm_differs_from_training" in r.stderr  # the shipped config's LR Mate
