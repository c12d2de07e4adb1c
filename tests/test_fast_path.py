"""The compiled fast path (core.kernels) against the readable reference: the same commands to 1e-12.

On recorded runs (tests/data/replay: every shipped task, both laws, replayed through the whole runtime with the fast
path on and off) and on random inputs: poses, gains, wrenches, Jacobians near and at singularities, commands beyond
the joint limits, non-finite wrenches.
"""

from pathlib import Path

import numpy as np
import pytest

from gac_runtime.core import geometry as G
from gac_runtime.core import kernels as K
from gac_runtime.core.laws import make_law
from gac_runtime.core.limits import DlsParams
from gac_runtime.model.registry import get_robot
from gac_runtime.robots.replay import ReplayRobot
from gac_runtime.runtime import Runtime, load_run_config

DATA = Path(__file__).parent / "data" / "replay"
pytestmark = pytest.mark.skipif(not K.AVAILABLE, reason="numba not installed")


def random_pose(rng, scale=0.3):
    return G.exp_se3(rng.normal(scale=scale, size=6))


def test_error_vectors_and_elastic_wrench_match_the_reference():
    rng = np.random.default_rng(0)
    e, f, A = np.zeros(6), np.zeros(6), np.zeros((3, 3))
    for _ in range(2000):
        g, g_d = random_pose(rng, 1.5), random_pose(rng, 1.5)
        k = np.exp(rng.uniform(0, 7, 6))
        K.gcev_into(g, g_d, e)
        np.testing.assert_allclose(e, G.gcev(g, g_d), rtol=0, atol=1e-12)
        K.cev_into(g, g_d, e)
        np.testing.assert_allclose(e, G.cev(g, g_d), rtol=0, atol=1e-12)
        K.elastic_wrench_into(g, g_d, k, f, A)
        np.testing.assert_allclose(f, G.elastic_wrench(g, g_d, k[:3], k[3:]), rtol=1e-13, atol=1e-12)


def test_lu_solve_matches_numpy_and_reports_a_singular_matrix():
    rng = np.random.default_rng(1)
    x, LU = np.zeros(6), np.zeros((6, 6))
    for _ in range(500):
        J = rng.normal(size=(6, 6))
        b = rng.normal(size=6)
        assert K.solve_into(J, b, x, LU)
        np.testing.assert_allclose(x, np.linalg.solve(J, b), rtol=1e-9, atol=1e-12)
    assert not K.solve_into(np.zeros((6, 6)), b, x, LU)


def test_the_compiled_kinematics_give_pinocchios_pose_and_jacobians_to_the_bit():
    from gac_runtime.model.kinematics import Kinematics

    desc = get_robot("lrmate200id7l")
    rng = np.random.default_rng(7)
    tool = G.make_pose(G.rotation_rpy(0.3, -0.2, 0.1), np.array([0.01, -0.02, 0.15]))
    ref, fast = Kinematics(desc, tool), Kinematics(desc, tool, fast=True)
    assert fast.fast and not ref.fast
    q_min, q_max = desc.limits()[:2]
    held = []
    for i in range(2000):
        q = rng.uniform(q_min, q_max) if i % 2 else np.zeros(6) + rng.normal(scale=1e-3, size=6) * (i % 3)
        q_view = np.frombuffer(q.tobytes(), dtype=float)  # read-only, as a link's decoded status may be
        ref.update(q)
        fast.update(q_view)
        # pinocchio's products in pinocchio's order: the same bits (contact is chaotic in round-off, so this matters)
        np.testing.assert_array_equal(fast.pose(), ref.pose())
        np.testing.assert_array_equal(fast.jacobian_body(), ref.jacobian_body())
        np.testing.assert_allclose(fast.jacobian_world(), ref.jacobian_world(), rtol=0, atol=1e-12)  # pinocchio's, on demand
        held.append((fast.pose(), fast.pose().copy()))
    # what an earlier update returned keeps its values (the monitor keeps the last tool position across ticks)
    assert all(np.array_equal(a, b) for a, b in held)
    # after another computation in pinocchio's data (gravity at another q), the world Jacobian is still the update's
    fast.update(q)
    fast.gravity(np.zeros(6))
    ref.update(q)
    np.testing.assert_allclose(fast.jacobian_world(), ref.jacobian_world(), rtol=0, atol=1e-12)


def test_the_compiled_task_and_ft_checks_give_the_reference_numbers():
    from gac_runtime.control.ft import FtConfig, FtProcessor
    from gac_runtime.control.task import load_task

    desc = get_robot("lrmate200id7l")
    rng = np.random.default_rng(8)
    task = load_task("default")
    for tau in (0.0, 0.02):
        ref = FtProcessor(FtConfig(lowpass_tau_s=tau), desc, np.array(desc.flange_T_tool), 0.008)
        fast = FtProcessor(FtConfig(lowpass_tau_s=tau), desc, np.array(desc.flange_T_tool), 0.008, fast=True)
        for p in (ref, fast):  # a bias, as after zeroing
            p.add_bias_sample(np.arange(6.0), np.eye(3))
            p.finish_bias()
        for i in range(500):
            g = task.g_d @ random_pose(rng, 0.05)
            raw = rng.normal(scale=20.0, size=6)
            (T_r, f_r), (T_f, f_f) = ref.contact(raw, g), fast.contact(np.frombuffer(raw.tobytes()), g)
            np.testing.assert_allclose(T_f, T_r, rtol=0, atol=1e-12)
            assert f_f == pytest.approx(f_r, rel=1e-13, abs=1e-12)
            np.testing.assert_allclose(task.insertion_fast(g), task.insertion(g), rtol=0, atol=1e-12)


@pytest.mark.parametrize("robot", ["lrmate200id7l", "fr3", "ur5e"])
@pytest.mark.parametrize("law", ["gac", "cac"])
def test_the_fast_law_gives_the_reference_commands_on_random_ticks_near_and_at_singularities(law, robot):
    """Six joints: an LU solve; the FR3's seven: the least-norm solve (J^+ V by QR), each against the SVD's DLS."""
    rng = np.random.default_rng(2)
    qdot_max = np.array(get_robot(robot).qdot_max) * 0.5
    n = qdot_max.size
    ref = make_law(law, [4, 4, 4, 1, 1, 1], 0.008, qdot_max, DlsParams())
    fast = make_law(law, [4, 4, 4, 1, 1, 1], 0.008, qdot_max, DlsParams(), fast=True)
    assert fast.fast and not ref.fast
    g_d = random_pose(rng)
    U, _, Vt = np.linalg.svd(rng.normal(size=(6, n)))
    for i in range(3000):
        # a Jacobian drifting through the damping threshold: sigma_min from 0.2 down to 0 and back, other values ~1
        s = np.array([2.0, 1.5, 1.0, 0.7, 0.4, abs(0.2 * np.cos(i / 150.0))])
        J = U @ np.diag(s) @ Vt[:6] + 1e-4 * np.sin(i / 7.0)
        g = g_d @ random_pose(rng, 0.05)
        T_e = rng.normal(scale=5.0, size=6)
        if i % 500 == 499:
            T_e[2] = np.nan  # a non-finite wrench: both send zero and reset the state alike
        k = np.exp(rng.uniform(2, 7, 6))
        d = 8.0 * np.sqrt(k)
        a, b = ref.step(g, g_d, J, T_e, k, d), fast.step(g, g_d, J, T_e, k, d)
        np.testing.assert_allclose(b.qdot, a.qdot, rtol=0, atol=1e-12 * max(1.0, np.abs(a.qdot).max()))
        np.testing.assert_allclose(fast.V, ref.V, rtol=0, atol=1e-12 * max(1.0, np.abs(ref.V).max()), equal_nan=True)
        assert b.scale == pytest.approx(a.scale, abs=1e-12) and b.damped == a.damped
        if i % 500 == 499:
            ref.reset(), fast.reset()
    assert fast.lu_ticks > 1000 and fast.svd_ticks > 3000 // fast.SVD_EVERY  # both paths ran


@pytest.mark.parametrize("robot", ["lrmate200id7l", "fr3", "ur5e"])
@pytest.mark.parametrize("law", ["gic", "cic"])
def test_the_fast_torque_law_gives_the_reference_torques_on_both_arms(law, robot):
    """GIC and CIC on the kernel (any joint count: the LR Mate's 6, the FR3's 7) against the reference, to 1e-12."""
    rng = np.random.default_rng(5)
    n = get_robot(robot).dof
    ref, fast = make_law(law, None, 0.002, None), make_law(law, None, 0.002, None, fast=True)
    assert fast.fast and not ref.fast
    g_d = random_pose(rng)
    for _ in range(500):
        g, J = g_d @ random_pose(rng, 0.1), rng.normal(size=(6, n))
        qdot, gravity = rng.normal(size=n), rng.normal(scale=20.0, size=n)
        k = np.exp(rng.uniform(2, 7, 6))
        d = 8.0 * np.sqrt(k)
        a = ref.torque(g, g_d, J, qdot, k, d, gravity)
        b = fast.torque(g, g_d, J, tuple(qdot), k, d, gravity)  # any sequence for qdot, as the links decode it
        for x, y in ((b.tau, a.tau), (b.wrench, a.wrench), (b.V, a.V)):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * max(1.0, np.abs(y).max()))
        assert b.tau is not fast.torque(g, g_d, J, qdot, k, d, gravity).tau  # each tick's torques its own array


@pytest.mark.parametrize("law", ["gac", "cac"])
def test_a_rehearsal_between_ticks_takes_the_svd_off_the_tick_and_changes_no_command(law):
    """The runtime's rehearsal (loop.rehearse_s) hands the law the last tick's J_b before the next status: its SVD
    becomes the Weyl reference, so far from singularities no tick takes one (not even every SVD_EVERY-th)."""
    rng = np.random.default_rng(4)
    qdot_max = np.array(get_robot("lrmate200id7l").qdot_max) * 0.5
    ref = make_law(law, [4, 4, 4, 1, 1, 1], 0.008, qdot_max, DlsParams())
    fast = make_law(law, [4, 4, 4, 1, 1, 1], 0.008, qdot_max, DlsParams(), fast=True)
    plain = make_law(law, [4, 4, 4, 1, 1, 1], 0.008, qdot_max, DlsParams(), fast=True)  # the same, never rehearsed
    g_d = random_pose(rng)
    U, _, Vt = np.linalg.svd(rng.normal(size=(6, 6)))
    J_prev, svd_far = None, 0
    for i in range(2000):
        far = i < 1000  # sigma_min 0.2 .. 0.5 (well above the 0.02 threshold), then through it and back
        s_min = 0.35 + 0.15 * np.sin(i / 40.0) if far else abs(0.2 * np.cos(i / 150.0))
        J = U @ np.diag([2.0, 1.5, 1.0, 0.7, 0.6, s_min]) @ Vt + 1e-3 * np.sin(i / 7.0)
        g = g_d @ random_pose(rng, 0.05)
        T_e = rng.normal(scale=5.0, size=6)
        k = np.exp(rng.uniform(2, 7, 6))
        d = 8.0 * np.sqrt(k)
        if J_prev is not None:
            for _ in range(1 + i % 3):  # once, or again and again (loop.rehearse_repeat)
                fast.refresh_reference(J_prev)  # what ControlStep.rehearse does with the law
        n_svd = fast.svd_ticks
        a, b, c = ref.step(g, g_d, J, T_e, k, d), fast.step(g, g_d, J, T_e, k, d), plain.step(g, g_d, J, T_e, k, d)
        if far and i > 0:  # the episode's first tick has no reference yet: it takes the SVD
            svd_far += fast.svd_ticks - n_svd
        np.testing.assert_allclose(b.qdot, a.qdot, rtol=0, atol=1e-12 * max(1.0, np.abs(a.qdot).max()))
        np.testing.assert_allclose(fast.V, ref.V, rtol=0, atol=1e-12 * max(1.0, np.abs(ref.V).max()))
        assert b.damped == a.damped and b.scale == pytest.approx(a.scale, abs=1e-12)
        # the rehearsals changed nothing the robot is sent, beyond the round-off of LU against SVD on the 16th ticks
        np.testing.assert_allclose(b.qdot, c.qdot, rtol=0, atol=1e-12 * max(1.0, np.abs(c.qdot).max()))
        J_prev = J
    assert svd_far == 0 and plain.svd_ticks >= 1000 // plain.SVD_EVERY  # without the rehearsal: every 16th tick
    # one SVD per wait, however many rehearsals, and none after a tick that took its own (its J_b is the reference)
    assert fast.svd_refreshes + fast.svd_ticks in (1999, 2000)
    assert fast.svd_ticks > 10  # near the singularity the tick still takes its own


@pytest.mark.parametrize("name", sorted(p.stem for p in DATA.glob("*.npz")))
def test_recorded_runs_give_the_same_commands_on_the_fast_path(name):
    task, law = name.rsplit("_", 1)
    rec = dict(np.load(DATA / f"{name}.npz"))
    sent = {}
    # (fast path, rehearsals before each state, compiled kinematics, cut every n-th ask, the tick as one call)
    runs = ((False, 0, False, 0, False), (True, 0, False, 0, False), (True, 3, False, 0, False), (True, 3, True, 0, False),
            (True, 3, True, 7, False), (True, 0, True, 0, True), (True, 3, True, 0, True), (True, 3, True, 7, True))
    for fast, rehearsals, kin, cut_every, compiled in runs:
        cfg = load_run_config(task=task, overrides={"controller.law": law, "controller.fast_path": fast,
                                                    "controller.fast_kinematics": kin, "controller.compiled_tick": compiled,
                                                    "loop.pacing": "robot", "gain_channel.enabled": False})
        robot = ReplayRobot(np.array(get_robot(cfg.robot.model).qdot_max) * cfg.controller.joint_speed_scale, rec,
                            rehearsals=rehearsals, cut_every=cut_every)
        rt = Runtime(cfg, robot)
        s = rt.run()
        assert rt.kin.fast == kin and (rt.step.compiled is not None) == compiled
        sent[fast, rehearsals, kin, cut_every, compiled] = (str(s.stop_reason), s.ticks, np.array([c for _, c in robot.sent]),
                                                            rt.step.peak_force, dict(rt.arbiter.counters))
        assert (robot.rehearsals == 0) if rehearsals == 0 else (robot.rehearsals >= 3 * (s.ticks - 1))  # 3 before each read
        # every 7th ask of status_waiting says a status is in: those rehearsals cut short before they run
        if cut_every:
            assert robot.rehearsals_cut > 0
        else:
            assert robot.rehearsals_cut == 0
    ref = sent[runs[0]]
    # the fast path; with rehearsals of the whole tick before every state; with the compiled kinematics too; with
    # those rehearsals cut short anywhere; the tick as one compiled call, rehearsed and not
    for key in runs[1:]:
        assert sent[key][:2] == ref[:2]
        np.testing.assert_allclose(sent[key][2], ref[2], rtol=0, atol=1e-12)
        assert sent[key][3] == pytest.approx(ref[3], rel=1e-12) and sent[key][4] == ref[4]


def test_the_compiled_limiter_shapes_any_stream_as_the_reference_does():
    from gac_runtime.core.limits import JointLimiter, JointLimits

    rng = np.random.default_rng(3)
    for trial in range(40):
        dt = [0.002, 0.004, 0.008][trial % 3]
        V = rng.uniform(0.5, 9, 6)
        limits = JointLimits(tuple(V), tuple(V * rng.uniform(2, 20, 6)), tuple(V * rng.uniform(2, 20, 6) * rng.uniform(5, 60, 6)))
        fast, ref = JointLimiter(limits, dt), JointLimiter(limits, dt)
        assert fast.fast
        t = np.zeros(6)
        for k in range(300):
            if k % int(rng.integers(1, 40)) == 0:
                t = rng.uniform(-1, 1, 6) * V * rng.uniform(0, 3) * (rng.random(6) < 0.8)
                if rng.random() < 0.05:
                    t[int(rng.integers(0, 6))] = np.nan
            fast.rehearse(rng.uniform(-3, 3, 6) * V)  # a rehearsal between ticks (loop.rehearse_s) changes nothing
            a, b = ref.reference(t), fast(t)
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * max(1.0, np.abs(a).max()))
            np.testing.assert_allclose(fast.a, ref.a, rtol=0, atol=1e-9 * max(1.0, np.abs(ref.a).max()))
            assert fast.limited == ref.limited and fast.at_rest == ref.at_rest
    with pytest.raises(ValueError, match="expected 6 values"):
        fast(np.zeros(5))


@pytest.mark.parametrize("spacing", ["interval", "samples"])
def test_the_compiled_stream_check_says_what_the_reference_says(spacing):
    from gac_runtime.core.limits import JointLimits, StreamCheck

    rng = np.random.default_rng(4)
    limits = JointLimits((1.0,) * 6, (10.0,) * 6, (200.0,) * 6)
    fast, ref = StreamCheck(limits, 0.008, spacing=spacing), StreamCheck(limits, 0.008, spacing=spacing)
    ref.fast = False
    assert fast.fast
    v, said = np.zeros(6), 0
    for k in range(3000):
        v = v + rng.normal(scale=[0.002, 0.01, 0.05][k % 3], size=6)
        x = v.copy()
        if k % 97 == 0:
            x[k % 6] = [np.nan, 1.9e306, -np.inf][k % 3]  # corrupted commands
        gap = 1 if rng.random() < 0.8 else int(rng.integers(2, 5))
        a, b = ref.feed(x, gap), fast.feed(x, gap)
        assert a == b, (k, a, b)
        said += a is not None
        for name in ("velocity", "acceleration", "jerk"):
            assert fast.peak[name] == pytest.approx(ref.peak[name], rel=1e-12) or fast.peak[name] == ref.peak[name]
    assert said > 100  # the stream broke the limits often: the messages were compared, not only the silences


def test_the_emulated_servo_moves_the_arm_as_its_reference_does():
    """The emulator's servo kernel against its numpy lines: two controllers fed the same stream (steps beyond the
    acceleration limit, reversals, a controlled stop) end in the same joint state, bit for bit, with the same peaks."""
    from gac_runtime.control.task import load_task
    from gac_runtime.emulator.controller import EmulatedController
    from gac_runtime.robots import LRMATE200ID7L
    from gac_runtime.transport.protocol import Command, CommandFlags

    task = load_task("default")
    fast, ref = EmulatedController(LRMATE200ID7L, task=task), EmulatedController(LRMATE200ID7L, task=task)
    ref._kernels = False
    assert fast._kernels
    fast.refuse_beyond_limits = ref.refuse_beyond_limits = False  # let the steps through to the servo
    rng = np.random.default_rng(9)
    sf, sr = fast.start_session(), ref.start_session()
    for k in range(400):
        v = tuple(rng.normal(scale=0.3 if k % 50 < 40 else 2.0, size=6))  # some steps far beyond the servo's room
        flags = CommandFlags.LAST if k == 399 else CommandFlags(0)
        sf, sr = fast.cycle(Command(sf.seq, flags, v)), ref.cycle(Command(sr.seq, flags, v))
        assert sf.q == sr.q and sf.qdot == sr.qdot, k
    cf, cr = fast.counters, ref.counters
    assert cf.peak_requested_step_ratio == cr.peak_requested_step_ratio > 1.0  # the stream asked for more than the room
    assert cf.peak_applied_accel_ratio == cr.peak_applied_accel_ratio <= 1.0 + 1e-12


def test_the_torque_driven_emulator_and_limiter_on_their_kernels_do_what_their_references_do():
    """The torque limiter (rate, range, non-finite entries), the emulated drive's torque check (within its limits, or
    which joint broke which limit) and the penetration probe (the peg pressed into the hole's walls) on their kernels:
    the same bits."""
    from gac_runtime.control.task import load_task
    from gac_runtime.core.limits import TorqueLimiter
    from gac_runtime.emulator.config import EmulatorConfig
    from gac_runtime.emulator.controller import EmulatedController
    from gac_runtime.model.kinematics import Kinematics
    from gac_runtime.robots import LRMATE200ID7L
    from gac_runtime.transport.protocol import CommandFlags, TorqueCommand

    rng = np.random.default_rng(11)
    for n in (6, 7):
        fast, ref = TorqueLimiter(np.full(n, 10.0), np.full(n, 100.0), 0.002), TorqueLimiter(np.full(n, 10.0), np.full(n, 100.0), 0.002)
        ref.fast = False
        for k in range(600):
            if k % 200 == 0:
                tau0 = None if k == 0 else rng.normal(size=n)
                fast.reset(tau0), ref.reset(tau0)
            want = rng.normal(scale=[0.05, 0.5, 20.0][k % 3], size=n) + (ref.last if ref.last is not None else 0.0)
            if k % 37 == 0:
                want[rng.integers(n)] = [np.nan, np.inf, -np.inf][k % 3]
            a, b = ref(want), fast(tuple(want))
            assert a.tobytes() == b.tobytes() and ref.limited == fast.limited, k
    task = load_task("paper_train")
    cfg = EmulatorConfig(cycle_s=0.002, actuation="torque")
    fast, ref = EmulatedController(LRMATE200ID7L, cfg, task=task), EmulatedController(LRMATE200ID7L, cfg, task=task)
    ref._kernels = ref.physics.kernels = False
    assert fast._kernels and fast.physics.kernels
    fast.refuse_beyond_limits = ref.refuse_beyond_limits = False  # count the broken limits, let the arm go on
    kin = Kinematics(LRMATE200ID7L)
    sf, sr = fast.start_session(), ref.start_session()
    down = kin.inverse(task.g_d @ G.exp_se3(np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0])), np.array(sf.q))  # below the bottom
    tau = kin.gravity(np.array(sf.q))
    for k in range(1500):
        q, qd = np.array(sf.q), np.array(sf.qdot)
        want = kin.gravity(q) + 60.0 * (down - q) - 8.0 * qd  # a joint PD pressing the peg into the hole
        tau = tau + np.clip(want - tau, -1.5, 1.5)
        send = tau.copy()
        if k % 97 == 0:
            send[k % 6] += [30.0, 1e4][k % 2]  # beyond the rate, beyond the range
        sf = fast.cycle(TorqueCommand(sf.seq, CommandFlags(0), tuple(send)))
        sr = ref.cycle(TorqueCommand(sr.seq, CommandFlags(0), tuple(send)))
        assert sf == sr, k
        assert fast.physics.penetration() == ref.physics.penetration()
    assert fast.counters == ref.counters and fast.counters.limit_violations > 10
    assert fast.counters.peak_penetration_m > 0.0  # the walls were touched


def test_the_emulators_safety_kernel_finds_the_joint_and_the_force_its_reference_does():
    """EmulatedController._check_safety's kernel: the first joint beyond a limit (as argmax of the reference's mask)
    and |-f - R^T m g| (contact_force's numbers) to 1e-12, on random rotations, forces and joints in and beyond limits;
    then two controllers pressing the peg into the hole's bottom until the protective stop: the same statuses."""
    from gac_runtime.control.task import load_task
    from gac_runtime.emulator.controller import EmulatedController
    from gac_runtime.robots import LRMATE200ID7L
    from gac_runtime.transport.protocol import Command, CommandFlags

    rng = np.random.default_rng(4)
    lo, hi = -np.ones(6), np.ones(6)
    for _ in range(2000):
        q = rng.uniform(-1.05, 1.05, 6)
        R = G.exp_so3(rng.normal(size=3))
        f, mg = rng.normal(scale=50.0, size=3), rng.normal(scale=20.0, size=3)
        j, force = K.emulator_safety(q, lo, hi, f, R.reshape(9), mg)
        out = (q < lo) | (q > hi)
        assert j == (int(np.argmax(out)) if out.any() else -1)
        F = -f - R.T @ mg
        assert force == pytest.approx(float(np.sqrt(F @ F)), rel=1e-12, abs=1e-12)
    task = load_task("default")
    fast, ref = EmulatedController(LRMATE200ID7L, task=task), EmulatedController(LRMATE200ID7L, task=task)
    ref._kernels = False
    sf, sr = fast.start_session(), ref.start_session()
    down = fast.kin.inverse(task.g_d, np.array(sf.q))  # the goal lies 20 mm below the bottom: pressing on it
    v = np.zeros(6)
    for k in range(2000):
        v = v + np.clip(np.clip(2.0 * (down - np.array(sf.q)), -0.3, 0.3) - v, -0.004, 0.004)  # within the arm's limits
        sf, sr = fast.cycle(Command(sf.seq, CommandFlags(0), tuple(v))), ref.cycle(Command(sr.seq, CommandFlags(0), tuple(v)))
        assert sf == sr, k
        if sf.bits.stopped:
            break
    assert fast.counters.protective_stops == ref.counters.protective_stops == 1
    assert fast.counters.peak_force_n == pytest.approx(ref.counters.peak_force_n, rel=1e-12)


def test_everything_the_loop_runs_is_compiled_before_the_link_connects():
    """``compile_all`` covers every kernel signature a run uses: nothing compiles inside the loop (a 1 s stall)."""
    from gac_runtime.runtime import make_robot
    from gac_runtime.runtime.config import torque_overrides

    K.compile_all()
    kernels = {n: getattr(K, n) for n in dir(K) if hasattr(getattr(K, n), "signatures")}
    before = {n: len(k.signatures) for n, k in kernels.items()}
    for law in ("gac", "cac", "gic"):
        torque = torque_overrides() if law == "gic" else {}
        cfg = load_run_config(task="default", overrides={"controller.law": law, "link.kind": "sim", "gain_channel.enabled": False,
                                                         **torque})
        rt = Runtime(cfg, make_robot(cfg, None))
        s = rt.run()
        assert s.success and rt.law.fast, s.message
    grown = {n: [str(x) for x in k.signatures] for n, k in kernels.items() if len(k.signatures) != before[n]}
    assert not grown, grown
