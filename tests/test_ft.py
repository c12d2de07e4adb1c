"""F/T processing recovers the external wrench on the tool from a raw reading with weight and bias."""

import numpy as np
from gac_runtime.robots import LRMATE200ID7L
import pytest

from gac_runtime.emulator.controller import EmulatedController, EmulatorConfig, FtSensorConfig
from gac_runtime.control.ft import FtConfig, FtProcessor
from gac_runtime.model.kinematics import Kinematics
from gac_runtime.control.schema import PoseConfig
from gac_runtime.transport.protocol import Command, CommandFlags

FT = FtConfig(tool_mass_kg=0.5, tool_com_m=(0.0, 0.0, 0.030), sensor_in_flange=PoseConfig((0, 0, 0.025), (0, 0, 0)))


def settle(c, n=60):
    s = c.status()
    for _ in range(n):
        s = c.cycle(Command(s.seq, CommandFlags(0), (0,) * 6))
    return s


@pytest.mark.parametrize("q_offset", [np.zeros(6), np.array([0.3, 0.2, -0.2, 0.6, 0.4, -0.8])])
def test_processed_wrench_equals_applied_wrench(robot, q_offset):
    bias = (0.8, -0.5, 1.2, 0.02, -0.01, 0.03)
    c = EmulatedController(robot, EmulatorConfig(ft=FtSensorConfig(bias=bias)))
    kin = Kinematics(robot)
    c.start_session(np.array(robot.q_home))
    proc = FtProcessor(FT, robot, np.array(robot.flange_T_tool), 0.008)
    s = settle(c)
    for _ in range(20):  # zero at rest, at home
        s = settle(c, 1)
        proc.add_bias_sample(np.array(s.wrench), kin.forward(s.q)[:3, :3])
    assert np.allclose(proc.finish_bias(), bias, atol=1e-3)
    # move to another orientation, then push on the tool tip with a known world wrench
    c.start_session(np.array(robot.q_home) + q_offset)
    F, tau = np.array([5.0, -3.0, 8.0]), np.array([0.2, 0.4, -0.3])
    c.physics.set_tool_wrench(F, tau)
    s = settle(c, 100)
    g = kin.forward(s.q)
    R = g[:3, :3]
    T_e = proc.process(np.array(s.wrench), R)
    assert np.allclose(T_e, np.concatenate((R.T @ F, R.T @ tau)), atol=0.02)


def test_without_contact_the_compensated_wrench_is_zero_in_any_orientation(robot):
    c = EmulatedController(robot, EmulatorConfig(ft=FtSensorConfig(bias=(0.3, 0.1, -0.2, 0.0, 0.01, 0.0))))
    kin = Kinematics(robot)
    proc = FtProcessor(FT, robot, np.array(robot.flange_T_tool), 0.008)
    c.start_session(np.array(robot.q_home))
    s = settle(c)
    proc.add_bias_sample(np.array(s.wrench), kin.forward(s.q)[:3, :3])
    proc.finish_bias()
    rng = np.random.default_rng(1)
    for _ in range(3):
        c.start_session(np.array(robot.q_home) + rng.uniform(-0.6, 0.6, 6))
        s = settle(c)
        T_e = proc.process(np.array(s.wrench), kin.forward(s.q)[:3, :3])
        assert np.abs(T_e).max() < 0.02
        # the raw reading itself is not zero: the weight moved between axes
        assert np.linalg.norm(np.array(s.wrench)[:3]) > 4.0


def test_lowpass_filters_a_step():
    cfg = FtConfig(tool_mass_kg=0.0, tool_com_m=(0, 0, 0), sensor_in_flange=PoseConfig(), lowpass_tau_s=0.05)
    proc = FtProcessor(cfg, LRMATE200ID7L, np.eye(4), 0.008)
    out = [proc.process(np.array([10.0, 0, 0, 0, 0, 0]), np.eye(3))[0] for _ in range(100)]
    assert out[0] == pytest.approx(10.0 * 0.008 / 0.058)
    assert out[5] < out[20] < out[99] and out[99] == pytest.approx(10.0, abs=0.01)
