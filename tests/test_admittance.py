"""The discrete laws: unit properties, and closed loops on the MuJoCo arm (velocity-servoed joints)."""

import numpy as np
import pytest

from gac_runtime.core import geometry as G
from gac_runtime.core.laws import (
    DlsParams,
    dls_inverse_apply,
    discrete_spectral_radius,
    make_law,
    scale_to_limits,
)
from gac_runtime.core.mapping import PAPER_MAPPING
from gac_runtime.emulator.physics import ArmPhysics

DT = 0.008
M = np.array([4.0, 4.0, 4.0, 1.0, 1.0, 1.0])


def test_scale_keeps_direction_and_reports(rng):
    qdot_max = np.array([1.0, 1.0, 2.0, 2.0, 2.0, 4.0])
    qdot = np.array([3.0, -0.5, 1.0, 0.0, 0.1, 2.0])
    out, s = scale_to_limits(qdot, qdot_max)
    assert s == pytest.approx(1.0 / 3.0)
    assert np.allclose(out, qdot * s)
    assert np.all(np.abs(out) <= qdot_max + 1e-12)
    same, s1 = scale_to_limits(qdot * 0.1, qdot_max)
    assert s1 == 1.0 and np.array_equal(same, qdot * 0.1)


def test_dls_is_exact_away_from_singularity_and_bounded_near_it(kin, robot, rng):
    kin.update(robot.q_home)
    J = kin.jacobian_body()
    V = rng.normal(size=6)
    qdot, s_min, damped = dls_inverse_apply(J, V, DlsParams())
    assert not damped and s_min > 0.02
    assert np.allclose(qdot, np.linalg.solve(J, V))
    # J5 = 0 aligns J4 and J6: a wrist singularity
    q = np.array(robot.q_home)
    q[4] = 0.0
    kin.update(q)
    J = kin.jacobian_body()
    qdot, s_min, damped = dls_inverse_apply(J, V, DlsParams())
    assert damped and s_min < 1e-9
    assert np.all(np.isfinite(qdot)) and np.linalg.norm(qdot) < 1e3
    # the damped solution still moves along V in the directions J can reach
    assert np.dot(J @ qdot, V) > 0.0


def test_discrete_stability_check():
    assert discrete_spectral_radius(4.0, 3162.0, 8 * np.sqrt(3162.0), DT) < 1.0
    # too little virtual inertia for this period: the explicit update goes unstable
    assert discrete_spectral_radius(0.3, 3162.0, 8 * np.sqrt(3162.0), DT) > 1.0


def test_unknown_law_and_bad_inertia():
    with pytest.raises(ValueError, match="law: expected one of"):
        make_law("pid", M, DT, np.ones(6))
    with pytest.raises(ValueError, match="M: expected 6 positive"):
        make_law("gac", [1, 1, 1], DT, np.ones(6))


def run_loop(law, phys, kin, g_d, k, seconds, wrench_world=None):
    d = PAPER_MAPPING.damping(k)
    for _ in range(int(round(seconds / DT))):
        q = phys.q
        kin.update(q)
        g = kin.pose()
        T_e_b = np.zeros(6)
        if wrench_world is not None:
            R = g[:3, :3]
            T_e_b = np.concatenate((R.T @ wrench_world[0], R.T @ wrench_world[1]))
        out = law.step(g, g_d, kin.jacobian_body(), T_e_b, k, d)
        phys.step(out.qdot, DT)
    return kin.forward(phys.q)


@pytest.mark.parametrize("law_name", ["gac", "cac"])
def test_closed_loop_converges_from_random_starts(robot, kin, rng, law_name):
    phys = ArmPhysics(robot)
    g_home = kin.forward(robot.q_home)
    k = PAPER_MAPPING.gains([0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    law = make_law(law_name, M, DT, np.array(robot.qdot_max) * 0.5)
    for trial in range(4):
        g_d = g_home @ G.exp_se3(np.r_[rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.2, 0.2, 3)])
        start = g_d @ G.exp_se3(np.r_[rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.26, 0.26, 3)])
        phys.reset(kin.inverse(start, robot.q_home))
        law.reset()
        g = run_loop(law, phys, kin, g_d, k, seconds=5.0)
        err = G.log_se3(G.se3_inverse(g_d) @ g)
        assert np.linalg.norm(err[:3]) < 1e-3, f"trial {trial}: position error {err[:3]}"
        assert np.linalg.norm(err[3:]) < 1e-2, f"trial {trial}: rotation error {err[3:]}"


def test_gac_settles_at_analytic_equilibrium_under_constant_wrench(robot, kin):
    """f_G(g*, g_d) = T_e: p* = p_d + R_d Kp^-1 R_d^T F; R* = R_d exp(theta n), sin(theta) = t / (2 k_r)."""
    phys = ArmPhysics(robot)
    g_home = kin.forward(robot.q_home)
    g_d = g_home @ G.make_pose(G.exp_so3([0.0, 0.3, 0.2]))  # tilted goal: body axes != world axes
    R_d = g_d[:3, :3]
    Kp = np.array([800.0, 1500.0, 400.0])
    k_r = 60.0
    k = np.r_[Kp, [k_r] * 3]
    F = np.array([6.0, -4.0, 3.0])
    n = np.array([1.0, 2.0, -1.0]) / np.sqrt(6.0)
    t = 3.0
    tau = R_d @ n * t
    phys.reset(kin.inverse(g_d, robot.q_home))
    phys.set_tool_wrench(F, tau)
    law = make_law("gac", M, DT, np.array(robot.qdot_max) * 0.5)
    g = run_loop(law, phys, kin, g_d, k, seconds=8.0, wrench_world=(F, tau))
    p_star = g_d[:3, 3] + R_d @ ((R_d.T @ F) / Kp)
    R_star = R_d @ G.exp_so3(n * np.arcsin(t / (2.0 * k_r)))
    assert np.linalg.norm(g[:3, 3] - p_star) < 1e-4
    assert G.rotation_angle(R_star.T @ g[:3, :3]) < 1e-4
    # and the residual of the balance itself
    R = g[:3, :3]
    T_e_b = np.concatenate((R.T @ F, R.T @ tau))
    assert np.allclose(G.elastic_wrench(g, g_d, Kp, [k_r] * 3), T_e_b, atol=0.02)
    # not where the Cartesian law would stop
    assert np.linalg.norm(g[:3, 3] - (g_d[:3, 3] + F / Kp)) > 1e-3


def test_cac_settles_at_its_own_equilibrium_under_constant_wrench(robot, kin):
    """K_C e_C = T_e^s: p* = p_d + Kp^-1 F in world axes, the same rotation as GAC for isotropic K_R."""
    phys = ArmPhysics(robot)
    g_d = kin.forward(robot.q_home) @ G.make_pose(G.exp_so3([0.0, 0.3, 0.2]))
    R_d = g_d[:3, :3]
    Kp = np.array([800.0, 1500.0, 400.0])
    k_r = 60.0
    F = np.array([6.0, -4.0, 3.0])
    n = np.array([1.0, 2.0, -1.0]) / np.sqrt(6.0)
    tau = R_d @ n * 3.0
    phys.reset(kin.inverse(g_d, robot.q_home))
    phys.set_tool_wrench(F, tau)
    law = make_law("cac", M, DT, np.array(robot.qdot_max) * 0.5)
    g = run_loop(law, phys, kin, g_d, np.r_[Kp, [k_r] * 3], seconds=8.0, wrench_world=(F, tau))
    assert np.linalg.norm(g[:3, 3] - (g_d[:3, 3] + F / Kp)) < 1e-4
    R_star = R_d @ G.exp_so3(n * np.arcsin(3.0 / (2.0 * k_r)))
    assert G.rotation_angle(R_star.T @ g[:3, :3]) < 1e-4


def test_velocity_limit_scaling_active_and_state_follows(robot, kin):
    phys = ArmPhysics(robot)
    g_d = kin.forward(robot.q_home) @ G.make_pose(p=[0.0, 0.0, -0.25])
    qdot_max = np.array(robot.qdot_max) * 0.02
    law = make_law("gac", M, DT, qdot_max)
    k = PAPER_MAPPING.gains(np.ones(6))
    scales = []
    for _ in range(50):
        kin.update(phys.q)
        J_b = kin.jacobian_body()
        out = law.step(kin.pose(), g_d, J_b, np.zeros(6), k, PAPER_MAPPING.damping(k))
        assert np.all(np.abs(out.qdot) <= qdot_max * (1 + 1e-12))
        assert not out.damped
        # anti-windup: the twist state is what the scaled command realises
        assert np.allclose(J_b @ out.qdot, out.V, atol=1e-9)
        scales.append(out.scale)
        phys.step(out.qdot, DT)
    assert min(scales) < 0.5
