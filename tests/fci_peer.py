"""Franka's own library driving an FCI robot, the way Franka's examples write it (pylibfranka 0.21.3: Robot,
start_torque_control / start_joint_velocity_control, readOnce, writeOnce, motion_finished), in a process of its own:
libfranka puts its caller's thread on SCHED_FIFO, which must not leak into the test's worker.

    python tests/fci_peer.py HOST torque|velocity|stall|step|errors [SECONDS]

Prints one JSON line: what the loop saw (cycles, the success rate, the exception libfranka raised, the state after).
"""

import json
import math
import sys
import time

import numpy as np
import pylibfranka as fr


def connect(host: str) -> fr.Robot:
    return fr.Robot(host, fr.RealtimeConfig.kIgnore)  # not a PREEMPT_RT kernel: kEnforce would refuse


def after(robot: fr.Robot, out: dict) -> dict:
    s = robot.read_once()
    out.update(mode=str(s.robot_mode), errors=str(s.current_errors), last_motion_errors=str(s.last_motion_errors))
    return out


def torque(host: str, seconds: float) -> dict:
    """A joint-space PD holding the start (libfranka's examples' shape), then motion_finished."""
    robot = connect(host)
    robot.set_collision_behavior([100.0] * 7, [100.0] * 7, [100.0] * 6, [100.0] * 6)
    ctl = robot.start_torque_control()
    state, _ = ctl.readOnce()
    q0, n, t0 = np.array(state.q), 0, time.monotonic()
    K, D = np.array([60.0] * 4 + [20.0] * 3), np.array([5.0] * 4 + [1.0] * 3)
    while True:
        state, dur = ctl.readOnce()
        n += 1
        cmd = fr.Torques(list(-K * (np.array(state.q) - q0) - D * np.array(state.dq)))
        if time.monotonic() - t0 >= seconds:
            cmd.motion_finished = True
            ctl.writeOnce(cmd)
            break
        ctl.writeOnce(cmd)
    out = {"cycles": n, "success_rate": state.control_command_success_rate, "wall_s": time.monotonic() - t0,
           "drift": float(np.abs(np.array(state.q) - q0).max())}
    return after(robot, out)


def velocity(host: str, seconds: float) -> dict:
    """Joints 4-6 through a smooth velocity pulse of peak 0.2 rad/s over ``seconds`` (integral 0.1 s x 1 rad/s)."""
    robot = connect(host)
    ctl = robot.start_joint_velocity_control(fr.ControllerMode.JointImpedance)
    state, _ = ctl.readOnce()
    q0, t = np.array(state.q), 0.0
    while True:
        state, dur = ctl.readOnce()
        t += dur.to_sec()
        v = 0.2 * 0.5 * (1.0 - math.cos(2.0 * math.pi * t / seconds)) if t < seconds else 0.0
        cmd = fr.JointVelocities([0.0, 0.0, 0.0, v, v, v, 0.0])
        if t >= seconds:
            cmd.motion_finished = True
            ctl.writeOnce(cmd)
            break
        ctl.writeOnce(cmd)
    return after(robot, {"moved": (np.array(state.q) - q0).tolist(), "success_rate": state.control_command_success_rate})


def until_reflex(robot: fr.Robot, torques) -> dict:
    """A torque motion whose n-th command is ``torques(n)``, until libfranka's ControlException: what it said."""
    ctl = robot.start_torque_control()
    n = 0
    try:
        while True:
            ctl.readOnce()
            n += 1
            ctl.writeOnce(fr.Torques(torques(n)))
    except fr.ControlException as e:
        return {"cycles": n, "exception": str(e)}


def stall(host: str, seconds: float) -> dict:
    """Zero torques, then a 50 ms stall of the loop at 0.3 s: the robot's communication reflex, then recovery."""
    robot = connect(host)

    def zero_then_stall(n: int) -> list[float]:
        if n == 300:
            time.sleep(0.05)
        return [0.0] * 7

    out = after(robot, until_reflex(robot, zero_then_stall))
    robot.automatic_error_recovery()
    for _ in range(3):  # the third state after the reply (once, under the parallel pass's load, the first one read
        s = robot.read_once()  # still said Reflex: a state sent before the reply, delivered after it)
    out.update(recovered_mode=str(s.robot_mode), recovered_errors=str(s.current_errors))
    return out


def step(host: str, seconds: float) -> dict:
    """A torque step of 80 N m on joint 1 (its range: 87) from one command to the next: the rate limit allows 1 N m a
    millisecond over the cycles since the last command taken, so only 80 missed commands before it would allow it (a
    5 N m step once passed after a 5-cycle gap of stale commands on a loaded host)."""
    robot = connect(host)
    return after(robot, until_reflex(robot, lambda n: [80.0 if n >= 100 else 0.0] + [0.0] * 6))


def errors(host: str, seconds: float) -> dict:
    """read_once until every index of a state whose one error flag cycles (the test's own server) has been seen."""
    robot = connect(host)
    seen, t0 = {}, time.monotonic()
    while len(seen) < 41 and time.monotonic() - t0 < seconds:
        s = robot.read_once()
        seen[int(round(s.m_load))] = str(s.current_errors)
    return {"seen": seen}


if __name__ == "__main__":
    host, what = sys.argv[1], sys.argv[2]
    seconds = float(sys.argv[3]) if len(sys.argv) > 3 else 2.0
    try:
        result = globals()[what](host, seconds)
    except fr.FrankaException as e:
        result = {"error": f"{type(e).__name__}: {e}"}
    print(json.dumps(result), flush=True)
