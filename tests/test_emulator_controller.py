"""The emulated controller's state machine: watchdog, stale commands, protective and joint-limit stops, F/T."""

import numpy as np
import pytest

from gac_runtime.emulator.controller import EmulatedController, EmulatorConfig, FtSensorConfig
from gac_runtime.transport.protocol import Command, CommandFlags, ErrorCode, StatusBits


@pytest.fixture
def ctrl(robot):
    # these tests drive the state machine with step commands: the limits check is tested on its own below
    c = EmulatedController(robot, EmulatorConfig(watchdog_cycles=10, refuse_beyond_limits=False))
    c.start_session(np.array(robot.q_home))
    return c


def move(c, qdot, n):
    s = c.status()
    for _ in range(n):
        s = c.cycle(Command(s.seq, CommandFlags(0), tuple(qdot)))
    return s


def test_valid_commands_move_the_arm_and_echo(ctrl):
    s0 = ctrl.status()
    s = move(ctrl, [0.2, 0, 0, 0, 0, 0], 25)
    assert s.seq == s0.seq + 25
    assert s.bits & StatusBits.READY and s.bits & StatusBits.COMMAND_RECEIVED and s.bits & StatusBits.IN_MOTION
    assert s.q[0] - s0.q[0] == pytest.approx(0.2 * 25 * 0.008, rel=0.1)
    assert ctrl.counters.commands_valid == 25 and ctrl.counters.cycles_missed == 0


def test_watchdog_trips_after_n_missing_cycles_and_stops(ctrl):
    move(ctrl, [0.5, -0.3, 0.3, 0, 0, 0], 40)
    stops = []
    for i in range(1, 31):
        s = ctrl.cycle(None)
        stops.append(bool(s.bits & StatusBits.WATCHDOG_STOP))
    assert stops.index(True) == 9  # the 10th cycle without a valid command
    assert s.error == ErrorCode.WATCHDOG
    assert np.abs(s.qdot).max() < 1e-3  # at standstill within the deceleration that follows
    # coasting before the watchdog: the arm kept the last velocity for the first cycles
    # and commands are ignored once stopped, until a new session
    q_before = np.array(s.q)
    s = move(ctrl, [0.5, 0, 0, 0, 0, 0], 10)
    assert np.abs(np.array(s.q) - q_before).max() < 1e-3
    s = ctrl.start_session(np.array(ctrl.robot.q_home))
    assert not s.bits.stopped and s.error == ErrorCode.NONE


def test_stale_and_future_commands_are_counted_not_valid(ctrl):
    s = ctrl.status()
    ctrl.cycle(Command(s.seq, CommandFlags(0), (0.1, 0, 0, 0, 0, 0)))
    s2 = ctrl.cycle(Command(s.seq, CommandFlags(0), (0.1, 0, 0, 0, 0, 0)))  # answers an old status
    ctrl.cycle(Command(s2.seq + 5, CommandFlags(0), (0.1, 0, 0, 0, 0, 0)))  # from the future
    assert ctrl.counters.commands_valid == 1
    assert ctrl.counters.commands_stale == 1 and ctrl.counters.commands_future == 1
    assert ctrl.status().cmd_stale == 1


def test_stale_commands_alone_trip_the_watchdog(ctrl):
    s = ctrl.status()
    old = s.seq
    for _ in range(12):
        s = ctrl.cycle(Command(old, CommandFlags(0), (0, 0, 0, 0, 0, 0)))
    assert s.bits & StatusBits.WATCHDOG_STOP


def test_protective_stop_on_contact_force(robot):
    c = EmulatedController(robot, EmulatorConfig(force_limit_n=50.0))
    c.start_session(np.array(robot.q_home))
    move(c, [0] * 6, 5)
    assert not c.status().bits.stopped
    c.physics.set_tool_wrench([0, 0, 80.0])
    s = move(c, [0] * 6, 3)
    assert s.bits & StatusBits.PROTECTIVE_STOP and s.error == ErrorCode.FORCE_LIMIT
    assert c.counters.protective_stops == 1 and c.counters.peak_force_n > 50.0


def test_joint_limit_stop(robot):
    c = EmulatedController(robot, EmulatorConfig(refuse_beyond_limits=False))
    q = np.array(robot.q_home)
    q[0] = robot.q_max[0] - 0.01
    c.start_session(q)
    s = move(c, [2.0, 0, 0, 0, 0, 0], 20)
    assert s.bits & StatusBits.ERROR and s.error == ErrorCode.JOINT_LIMIT


def test_speed_limit_clamps_uniformly(ctrl, robot):
    qdot = np.array(robot.qdot_max) * np.array([3.0, 0.3, 0, 0, 0, 0])
    move(ctrl, qdot, 3)
    assert ctrl.counters.speed_clamped == 3
    assert np.allclose(ctrl.qdot_cmd, qdot / 3.0)


def test_last_command_ends_the_session(ctrl):
    s = ctrl.status()
    ctrl.cycle(Command(s.seq, CommandFlags.LAST, (0,) * 6))
    assert not ctrl.active and not ctrl.status().bits & StatusBits.READY


def test_ft_reading_is_weight_plus_bias_plus_noise(robot):
    bias = (1.0, -2.0, 0.5, 0.01, 0.02, -0.03)
    c = EmulatedController(robot, EmulatorConfig(ft=FtSensorConfig(bias=bias, noise_force_n=0.1, noise_torque_nm=0.001)), seed=3)
    c.start_session(np.array(robot.q_home))
    readings = np.array([move(c, [0] * 6, 1).wrench for _ in range(400)])
    mean, std = readings.mean(axis=0), readings.std(axis=0)
    # peg pointing down: its 0.5 kg weight loads the sensor along +z of the sensor frame
    assert mean[2] - bias[2] == pytest.approx(0.5 * 9.81, abs=0.05)
    assert np.allclose(mean[[0, 1]], bias[:2], atol=0.05)
    assert std[:3] == pytest.approx([0.1] * 3, rel=0.2)


def test_a_command_that_steps_in_velocity_is_refused_and_stops_the_arm(robot):
    """The 0.1 main applied it (scaled to the speed limit): J1 jumped 6 rad/s in one cycle and the run went on."""
    c = EmulatedController(robot)
    c.start_session(np.array(robot.q_home))
    s = move(c, [0.003, 0, 0, 0, 0, 0], 1)  # from rest: within J1's acceleration and jerk limits
    assert not s.bits.stopped and c.counters.limit_violations == 0
    s = c.cycle(Command(s.seq, CommandFlags(0), (1.9e306, 0, 0, 0, 0, 0)))  # qdot[0]'s top exponent bit flipped
    assert s.bits & StatusBits.ERROR and s.error == ErrorCode.COMMAND_LIMIT
    assert abs(c.qdot_cmd[0]) <= 0.003 + 1e-12  # the command was never applied; the arm decelerates from 0.003
    assert c.counters.limit_violations == 1 and "beyond the limits" in c.alarm_detail
    for _ in range(20):
        s = c.cycle(None)
    assert np.abs(s.qdot).max() < 1e-3


def test_a_stale_command_is_applied_in_order_and_checked_an_older_one_dropped(robot):
    """A stale command (it answers an older status) is still applied when it is newer than the one the servo follows,
    and so it is judged as a valid one is: the stream the checks see is the one the servo runs (before, a reordered
    command reached the servo unchecked, and its successor was judged against the one before it: a false jerk). One
    older than what the servo follows is dropped: applying it would step the velocity back."""
    c = EmulatedController(robot)
    s0 = c.start_session(np.array(robot.q_home))
    s1 = c.cycle(Command(s0.seq, CommandFlags(0), (0.001, 0, 0, 0, 0, 0)))
    s2 = c.cycle(None)  # the command answering s1 is late: it arrives while s2 is the latest
    s3 = c.cycle(Command(s1.seq, CommandFlags(0), (0.002, 0, 0, 0, 0, 0)))
    assert c.counters.commands_stale == 1 and c.qdot_cmd[0] == pytest.approx(0.002)  # applied
    c.cycle(Command(s3.seq, CommandFlags(0), (0.003, 0, 0, 0, 0, 0)))
    c.cycle(Command(s2.seq, CommandFlags(0), (0.0025, 0, 0, 0, 0, 0)))  # older than the applied one: dropped
    assert c.counters.commands_stale_dropped == 1 and c.qdot_cmd[0] == pytest.approx(0.003)
    assert c.counters.limit_violations == 0 and c.counters.jerk_violations == 0
    s = c.status()
    late = c.cycle(Command(s.seq - 1, CommandFlags(0), (2.0, 0, 0, 0, 0, 0)))  # a stale step of 2 rad/s: refused
    assert late.bits & StatusBits.ERROR and late.error == ErrorCode.COMMAND_LIMIT
    assert abs(c.qdot_cmd[0]) <= 0.003 + 1e-12 and c.counters.limit_violations == 1
