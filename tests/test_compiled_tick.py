"""The tick as one compiled call (control.compiled, core.tick) against the readable reference: the same commands to
1e-12, the same stops with the same messages. (The admittance laws' recorded runs of every shipped task are replayed
on it in tests/test_fast_path.py and tests/test_replay.py.)

On recorded runs (tests/data/replay_torque, tools/record_torque_replays.py: the in-process LR Mate at 2 ms and FR3 at
1 ms, GIC and CIC, three tasks, and the FR3's GAC and CAC, its posture in the null space; the shipped schedule; reset,
bias and control states alike) replayed through the whole runtime three ways: the reference (fast_path off), the kernels section by section, the compiled tick. Then the parts a
replay of the shipped schedule does not reach: a policy's MLP on either input, the gain channel's gains and damping,
a sensor zeroed or pushed under the runtime, G(q) against pinocchio.
"""

import json
import time
from pathlib import Path

import numpy as np
import pytest

from gac_runtime.control.stop import StopReason
from gac_runtime.core import kernels as K
from gac_runtime.core import tick as T
from gac_runtime.core.mapping import PAPER_MAPPING
from gac_runtime.model.registry import get_robot
from gac_runtime.robots.replay import ReplayRobot
from gac_runtime.runtime import Runtime, load_run_config
from gac_runtime.runtime.config import in_process_overrides
from gac_runtime.transport import gain_protocol as GP

DATA = Path(__file__).parent / "data" / "replay_torque"
OUTCOMES = json.loads((DATA / "outcomes.json").read_text())
pytestmark = pytest.mark.skipif(not K.AVAILABLE, reason="numba not installed")
PATHS = {"reference": {"controller.fast_path": False}, "kernels": {"controller.compiled_tick": False}, "compiled": {}}


def replay(name: str, path: str, rec=None, source=None, hook=None, overrides=(), task=None, rehearsals=3):
    """(summary, runtime, commands sent) of recording ``name`` replayed on ``path``; ``hook(rt, t)`` after each control
    tick. ``name``: a torque run of tests/data/replay_torque, or an admittance run of tests/data/replay (the LR Mate
    over the gac link at 8 ms, rehearsed three times before each state)."""
    law = name.rsplit("_", 1)[1]
    if name not in OUTCOMES:
        cfg = load_run_config(task=name[:-4], overrides={"controller.law": law, "loop.pacing": "robot",
                                                          "gain_channel.enabled": False, **PATHS[path], **dict(overrides)})
        rec = dict(np.load(DATA.parent / "replay" / f"{name}.npz")) if rec is None else rec
        robot = ReplayRobot(np.array(get_robot(cfg.robot.model).qdot_max) * cfg.controller.joint_speed_scale, rec,
                            rehearsals=rehearsals)
    else:
        robot_model = name.split("_")[0]
        period = OUTCOMES[name]["period_s"]
        cfg = load_run_config(task=name[len(robot_model) + 1:-4], overrides={
            "controller.law": law, "loop.pacing": "robot", "gain_channel.enabled": False, "robot.model": robot_model,
            **in_process_overrides(law, period), **PATHS[path], **dict(overrides)})
        desc = get_robot(robot_model)
        rec = dict(np.load(DATA / f"{name}.npz")) if rec is None else rec
        if law in ("gac", "cac"):  # (the FR3's admittance runs: seven joints through the joint-velocity generator)
            robot = ReplayRobot(np.array(desc.qdot_max) * cfg.controller.joint_speed_scale, rec, rehearsals=rehearsals)
        else:
            robot = ReplayRobot(desc.qdot_max, rec, torque=(desc.torque.tau_max, desc.torque.tau_rate_max, period))
    rt = Runtime(cfg, robot, task, source=source)
    if hook is not None:
        rt.on_tick = lambda t, state, r, qdot: hook(rt, t)
    assert (rt.step.compiled is not None) == (path == "compiled")
    s = rt.run()
    return s, rt, np.array([c for _, c in robot.sent])


def assert_same(runs):
    (s0, rt0, tau0), *others = runs
    for s, rt, tau in others:
        assert (s.stop_reason, s.ticks, s.message) == (s0.stop_reason, s0.ticks, s0.message)
        assert tau.shape == tau0.shape
        np.testing.assert_allclose(tau, tau0, rtol=0, atol=1e-12 * max(1.0, np.abs(tau0).max()))
        assert rt.step.peak_force == pytest.approx(rt0.step.peak_force, rel=1e-12)
        assert dict(rt.arbiter.counters) == dict(rt0.arbiter.counters)


@pytest.mark.parametrize("name", sorted(OUTCOMES))
def test_recorded_in_process_runs_give_the_reference_commands_on_the_compiled_tick(name):
    runs = [replay(name, path) for path in PATHS]
    assert_same(runs)
    compiled = runs[2][1].step.compiled
    assert compiled.I[T.I_SOURCE] == T.SOURCE_PHASES and compiled.I[T.I_NULL] == name.startswith("fr3")
    s, rt, cmd = runs[0]
    pushed = 1.0 if rt.step.law.actuation == "torque" else 0.01  # N m, rad/s: the law ran, and moved the arm
    assert rt.ep.control_ticks > 300 and len(cmd) >= s.ticks and np.abs(cmd).max() > pushed
    if rt.step.law.actuation != "torque":  # the compiled solve took the ticks, the SVD only its refreshes
        law = runs[2][1].step.law
        assert law.lu_ticks > 10 * max(1, law.svd_ticks) and cmd.shape[1] == 7
    if OUTCOMES[name]["states"] < 1500:  # the whole episode recorded: it ends as it did on the arm
        assert str(s.stop_reason) == OUTCOMES[name]["stop_reason"] and s.ticks == OUTCOMES[name]["ticks"]


@pytest.mark.parametrize("name", ["fr3_case1_gac", "fr3_case1_cac"])
def test_unrehearsed_the_fr3s_admittance_takes_the_svd_every_16th_tick_and_keeps_the_reference_commands(name):
    """No rehearsal refreshes the Weyl reference: every 16th tick takes the DLS by SVD (the compiled tick's own Jacobi
    SVD against numpy's LAPACK on the reference), the null space then by that SVD's pinv, as the reference adds it."""
    runs = [replay(name, path, rehearsals=0) for path in PATHS]
    assert_same(runs)
    law = runs[2][1].step.law
    assert law.svd_ticks >= law.lu_ticks // 16 - 1 > 10


def test_the_compiled_null_space_velocity_is_the_pinv_projectors():
    """``null_space_velocity_into`` (least-norm solve) and ``null_space_velocity_svd_into`` (the Jacobi SVD's pinv,
    truncated) against NullSpace.velocity on random FR3 configurations, posture errors and task commands near the
    joint-speed limits (so that the posture part is shrunk), J near singular for the SVD's; the solve False where J
    has a zero row (its callers reach it only once Weyl's bound has proven J_b far from singular)."""
    from gac_runtime.core.kernels import jacobi_svd_into
    from gac_runtime.core.redundancy import NullSpace, NullSpaceParams
    from gac_runtime.core.tick import null_space_velocity_into, null_space_velocity_svd_into

    desc = get_robot("fr3")
    qdot_max = np.array(desc.qdot_max)
    ns = NullSpace(7, qdot_max, NullSpaceParams(velocity_gain=4.0))
    rng = np.random.default_rng(5)
    shrunk = 0
    for _ in range(200):
        J = rng.normal(size=(6, 7))
        q, q_0 = rng.uniform(-2, 2, 7), rng.uniform(-2, 2, 7)
        task = rng.uniform(-1, 1, 7) * qdot_max * rng.uniform(0.2, 1.0)
        ns.reset(q_0)
        want = ns.velocity(J, q, task)
        got = task.copy()
        assert null_space_velocity_into(J, q, q_0, 4.0, qdot_max, got, np.empty(7), np.empty(6), np.empty(6),
                                        np.empty((7, 6)), np.empty((6, 6)))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * max(1.0, np.abs(want).max()))
        shrunk += bool(np.any(np.abs(want) >= qdot_max * (1 - 1e-12)))
        U, sv, Vt = np.linalg.svd(J)  # rank 5 within rcond now and then: the pinv's truncation decides
        sv[-1] = rng.choice([sv[-1], 1e-3, 1e-9, 0.0])
        J = (U * sv) @ Vt[:6]
        ns.reset(q_0)
        want = ns.velocity(J, q, task)
        W, Z, s = np.empty((7, 6)), np.empty((6, 6)), np.empty(6)
        jacobi_svd_into(J, W, Z, s)
        got = task.copy()
        null_space_velocity_svd_into(W, s, ns.params.rcond, q, q_0, 4.0, qdot_max, got, np.empty(7))
        kept = sv[sv > ns.params.rcond * sv.max()]  # either side's projector is off by ~eps x the kept part's cond
        tol = 1e-12 * max(1.0, kept.max() / kept.min() / 100.0) * max(1.0, np.abs(4.0 * (q_0 - q)).max())
        np.testing.assert_allclose(got, want, rtol=0, atol=tol)
    assert shrunk > 20  # the shrink was exercised
    J = rng.normal(size=(6, 7))
    J[5] = 0.0  # rank 5: no least-norm solve, nothing added
    got = task.copy()
    assert not null_space_velocity_into(J, q, q_0, 4.0, qdot_max, got, np.empty(7), np.empty(6), np.empty(6),
                                        np.empty((7, 6)), np.empty((6, 6)))
    np.testing.assert_array_equal(got, task)


def _policy(input_kind: str, seed: int):
    from gac_runtime.learning.policy import Checkpoint, PolicySchedule

    rng = np.random.default_rng(seed)
    sizes = (6, 64, 32, 6)
    weights = [(rng.normal(scale=1.0 / np.sqrt(a), size=(b, a)), rng.normal(scale=0.1, size=b)) for a, b in zip(sizes, sizes[1:])]
    meta = {"input_mean": rng.normal(scale=1e-3, size=6).tolist(), "input_std": rng.uniform(1e-3, 1e-2, 6).tolist()}
    ckpt = Checkpoint("random.pt", input_kind, "gic", sizes[1:-1], PAPER_MAPPING.to_dict(), weights, meta)
    return lambda: PolicySchedule(ckpt, PAPER_MAPPING)


@pytest.mark.parametrize("name,input_kind", [("lrmate200id7l_case1_gic", "gcev"), ("fr3_default_cic", "cev"),
                                             ("case1_gac", "gcev"), ("case2_cac", "cev")])
def test_a_policys_mlp_on_the_compiled_tick_gives_the_numpy_forward_passs_torques(name, input_kind):
    make = _policy(input_kind, 11)
    runs = [replay(name, path, source=make()) for path in PATHS]
    assert_same(runs)
    assert runs[2][1].step.compiled.I[T.I_SOURCE] == T.SOURCE_MLP
    ks = [rt.arbiter.k for _, rt, _ in runs]
    assert not np.allclose(ks[0], runs[0][1].arbiter.safe_k)  # the policy's gains, not a fallback's
    np.testing.assert_allclose(ks[2], ks[0], rtol=1e-12)


class _Sweep:
    """A gain source with no compiled form: its stiffness is handed to the compiled tick."""

    input, index, phase, name = "gcev", 0, "sweep", "Sweep"

    def reset(self):
        pass

    def stiffness(self, e, t):
        return np.array([300.0, 300.0, 100.0 + 200.0 * t, 50.0, 50.0, 50.0]) * (1.0 + np.abs(e).sum())


@pytest.mark.parametrize("name", ["lrmate200id7l_case2_gic", "default_gac"])
def test_a_gain_source_with_no_compiled_form_hands_its_stiffness_in(name):
    runs = [replay(name, path, source=_Sweep()) for path in PATHS]
    assert_same(runs)
    assert runs[2][1].step.compiled.I[T.I_SOURCE] == T.SOURCE_GIVEN


@pytest.mark.parametrize("name", ["fr3_default_gic", "case1_cac"])
def test_gains_and_damping_from_the_channel_and_their_timeout_apply_as_on_the_reference(name):
    """Control tick 50: gains with damping; 150: HOLD; 250: DEFAULTS; 300: gains beyond the bounds (clamped); 400:
    gains received 10 s ago (the lease ends at the next tick: the safe gains)."""
    zero3, zero6 = (0.0,) * 3, (0.0,) * 6
    persist = GP.GainFlags.PERSIST
    packets = {50: (GP.GainFlags.DAMPING | persist, (800.0, 900.0, 300.0), (30.0, 40.0, 50.0), (60.0, 60.0, 40.0, 3.0, 3.0, 3.0)),
               150: (GP.GainFlags.HOLD | persist, zero3, zero3, zero6), 250: (GP.GainFlags.DEFAULTS, zero3, zero3, zero6),
               300: (persist, (5000.0, 5000.0, 5000.0), (1.0, 1.0, 1.0), zero6), 400: (GP.GainFlags(0), (500.0,) * 3, (50.0,) * 3, zero6)}

    def hook(rt, t):
        i = round(t / rt.dt)
        if i in packets:
            flags, kp, kr, kd = packets[i]
            rt.arbiter.on_gain(GP.Gain(i, flags, kp, kr, kd), time.monotonic() - (10.0 if i == 400 else 0.0))

    runs = [replay(name, path, hook=hook) for path in PATHS]
    assert_same(runs)
    c = runs[0][1].arbiter.counters
    assert c["accepted"] == 5 and c["timeouts"] == 1 and c["clamped"] == 1
    np.testing.assert_allclose(runs[2][1].arbiter.k, runs[0][1].arbiter.k, rtol=1e-12)


@pytest.mark.parametrize("name", ["lrmate200id7l_default_cic", "case2_gac"])
def test_a_sensor_zeroed_or_pushed_under_the_runtime_stops_both_paths_with_the_same_message(name):
    rec = dict(np.load((DATA if name.startswith(("lrmate", "fr3")) else DATA.parent / "replay") / f"{name}.npz"))
    for change in ("zeroed", "pushed"):
        r = {k: v.copy() for k, v in rec.items()}
        if change == "zeroed":
            r["wrench"][int(0.7 * len(r["q"])):] = 0.0  # a foreign "set software bias": every axis to zero in one sample
        else:
            r["wrench"][int(0.5 * len(r["q"])):, 2] += 8.0  # a phantom 8 N that no contact gives back
        runs = [replay(name, path, rec=r) for path in PATHS]
        assert_same(runs)
        assert runs[0][0].stop_reason is StopReason.FT_FAULT, runs[0][0].message


@pytest.mark.parametrize("name", ["default_gac", "lrmate200id7l_default_gic"])
def test_a_goal_the_controller_is_told_wrongly_moves_the_compiled_ticks_goal_as_the_references(name):
    """hole.pose_error: each episode gives the controller its own g_d (drawn from episode.seed), not the task's."""
    from dataclasses import replace

    from gac_runtime.control.task import PoseErrorConfig, Task, load_task

    base = load_task("default")
    task = Task(replace(base.cfg, hole=replace(base.cfg.hole, pose_error=PoseErrorConfig((0.002, 0.002, 0.0)))))
    runs = [replay(name, path, task=task, overrides={"episode.seed": 4}) for path in PATHS]
    assert_same(runs)
    rt = runs[2][1]
    assert not np.allclose(rt.step.g_d, task.g_d)  # the told goal is not the true one
    np.testing.assert_array_equal(rt.step.compiled.P[rt.step.compiled.I[T.O_GD]:][:16], rt.step.g_d.ravel())


@pytest.mark.parametrize("robot", ["lrmate200id7l", "fr3", "ur5e"])
def test_the_compiled_gravity_is_pinocchios(robot):
    from gac_runtime.core.tick import chain_gravity_into
    from gac_runtime.model.kinematics import Kinematics

    desc = get_robot(robot)
    kin = Kinematics(desc, np.array(desc.flange_T_tool), fast=True)
    mass, lever, gvec = kin.chain_inertial()
    axes = kin._chain[1]
    R_w, p_w = kin._chain[4], kin._chain[5]
    rng = np.random.default_rng(2)
    q_min, q_max, _ = desc.limits()
    tau = np.zeros(desc.dof)
    for _ in range(300):
        q = rng.uniform(q_min, q_max)
        kin.update(q)
        chain_gravity_into(R_w, p_w, axes, mass, lever, gvec, tau)
        want = kin.gravity(q)
        np.testing.assert_allclose(tau, want, rtol=0, atol=1e-12 * max(1.0, np.abs(want).max()))


def test_what_has_no_compiled_tick_says_why():
    from gac_runtime.control.compiled import CompiledTick

    rec = dict(np.load(DATA / "fr3_default_gic.npz"))
    for overrides, why in (({"robot.model": "fr3", "link.kind": "sim"}, None), ({"controller.fast_path": False}, "reference path"),
                           ({"controller.fast_kinematics": False}, "pinocchio's")):
        cfg = load_run_config(overrides={"gain_channel.enabled": False, **overrides})
        desc = get_robot(cfg.robot.model)
        rt = Runtime(cfg, ReplayRobot(desc.qdot_max, {k: v[:, :desc.dof] if v.ndim == 2 and k != "wrench" else v
                                                      for k, v in rec.items()}))
        if why is None:  # the FR3's admittance (seven joints, the null space) has one
            assert rt.step.law.actuation == "velocity" and isinstance(rt.step.compiled, CompiledTick)
            continue
        assert rt.step.compiled is None
        assert why in CompiledTick.build(rt.step)
