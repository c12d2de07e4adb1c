"""pinocchio kinematics against MuJoCo on the one shared model file, for each arm (the LR Mate and the FR3)."""

import mujoco
import numpy as np
import pytest

from gac_runtime.core import geometry as G
from gac_runtime.model.kinematics import IKError, Kinematics
from gac_runtime.emulator.physics import ArmPhysics
from gac_runtime.model.registry import ROBOTS


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request):
    return ROBOTS[request.param]


@pytest.fixture(scope="module")
def kin(robot):
    return Kinematics(robot)


def random_configs(robot, rng, n):
    lo, hi, _ = robot.limits()
    return rng.uniform(lo * 0.9, hi * 0.9, size=(n, robot.dof))


def random_tool(rng):
    return G.make_pose(G.exp_so3(rng.uniform(-1.5, 1.5, 3)), rng.uniform(-0.1, 0.2, 3))


@pytest.mark.parametrize("tool", ["default", "random"])
def test_pose_and_jacobians_match_mujoco(robot, rng, tool):
    flange_T_tool = None if tool == "default" else random_tool(rng)
    kin = Kinematics(robot, flange_T_tool)
    phys = ArmPhysics(robot, flange_T_tool, scene=None)
    m, d = phys.model, phys.data
    for q in random_configs(robot, rng, 50):
        d.qpos[phys.qpos_adr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        kin.update(q)
        g = kin.pose()
        assert np.allclose(g, phys.tool_pose(), atol=1e-9, rtol=0)
        jacp, jacr = phys.jacobians()
        J_s = kin.jacobian_world()
        assert np.allclose(J_s[:3], jacp, atol=1e-9, rtol=0)
        assert np.allclose(J_s[3:], jacr, atol=1e-9, rtol=0)
        R = g[:3, :3]
        J_b = kin.jacobian_body()
        assert np.allclose(J_b[:3], R.T @ jacp, atol=1e-9, rtol=0)
        assert np.allclose(J_b[3:], R.T @ jacr, atol=1e-9, rtol=0)
        # forward() agrees with update()+pose()
        assert np.allclose(kin.forward(q), g, atol=1e-12)


def test_body_jacobian_maps_qdot_to_body_twist(kin, robot, rng):
    """V^b = (g^-1 gdot)^v = J_b qdot, checked by finite differences on SE(3)."""
    q = random_configs(robot, rng, 1)[0]
    qdot = rng.normal(size=robot.dof)
    h = 1e-6
    g0, g1 = kin.forward(q), kin.forward(q + h * qdot)
    V_fd = G.log_se3(G.se3_inverse(g0) @ g1) / h
    kin.update(q)
    assert np.allclose(kin.jacobian_body() @ qdot, V_fd, atol=1e-5)


def test_gravity_matches_mujoco(robot, kin, rng):
    phys = ArmPhysics(robot, scene=None)
    m, d = phys.model, phys.data
    for q in random_configs(robot, rng, 20):
        d.qpos[phys.qpos_adr] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        assert np.allclose(kin.gravity(q), d.qfrc_bias[phys.dof_adr], atol=1e-9)


def test_model_matches_published_kinematics(kin, robot):
    """At q = 0 the flange sits where the maker's kinematics put it: the LR Mate's at x = 0.050 + 0.420 + 0.080,
    z = 0.330 + 0.440 + 0.035, its z axis world +x (ROS-Industrial); the FR3's (frame F) at x = 0.088,
    z = 0.333 + 0.316 + 0.384 - 0.107, its z axis world -z (Franka's DH table); the UR5e's at UR's DH parameters,
    x = a2 + a3, y = -(d4 + d6), z = d1 - d5 (0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996 m), its z axis world -y."""
    g = kin.forward(np.zeros(robot.dof))
    tip = kin.flange_T_tool[:3, 3]
    total_mass = sum(i.mass for i in kin.model.inertias)
    if robot.name == "lrmate200id7l":
        assert np.allclose(g[:3, 3], [0.550 + tip[2], 0.0, 0.805], atol=1e-12)
        assert 20.0 < total_mass < 30.0
    elif robot.name == "ur5e":
        assert np.allclose(g[:3, 3], [-0.425 - 0.3922, -(0.1333 + 0.0996) - tip[2], 0.1625 - 0.0997], atol=1e-12)
        assert np.allclose(g[:3, 2], [0.0, -1.0, 0.0], atol=1e-12)
        assert 21.0 < total_mass < 22.5  # Menagerie's links (21.0 kg), the sensor and the peg
    else:
        assert np.allclose(g[:3, 3], [0.088, 0.0, 0.926 - tip[2]], atol=1e-12)
        assert np.allclose(g[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)
        assert 18.0 < total_mass < 19.5  # Menagerie's links (17.6 kg), the sensor and the peg


def test_home_points_the_peg_down(kin, robot):
    g = kin.forward(robot.q_home)
    assert np.allclose(g[:3, 2], [0.0, 0.0, -1.0], atol=1e-4)
    assert kin.within_limits(robot.q_home)


def test_ik_round_trip(kin, robot, rng):
    q_home = np.array(robot.q_home)
    for _ in range(10):
        g_target = kin.forward(q_home) @ G.exp_se3(np.r_[rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.3, 0.3, 3)])
        q = kin.inverse(g_target, q_home)
        assert np.allclose(kin.forward(q), g_target, atol=1e-6)


def test_ik_unreachable_raises(kin, robot):
    with pytest.raises(IKError, match="did not converge"):
        kin.inverse(G.make_pose(p=[3.0, 0.0, 0.5]), robot.q_home)
