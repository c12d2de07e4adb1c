"""Setting up a cell: `gac teach` (the hole pose from the peg held in it) and `gac ft-calibrate` (tool mass and COM).

Both run on any ``Robot`` link; they hold the arm (teach) or move it through a few wrist poses with jerk-limited
joint motions (calibrate), answering every status, and never run the admittance law.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from gac_runtime.common.errors import RobotError, UsageError
from gac_runtime.common.log import get_logger
from gac_runtime.control.ft import FtProcessor
from gac_runtime.control.motion import arrived, joint_move_velocity
from gac_runtime.control.schema import PoseConfig
from gac_runtime.control.task import TaskConfig
from gac_runtime.core import geometry as G
from gac_runtime.model.kinematics import Kinematics
from gac_runtime.robots.base import Robot

log = get_logger(__name__)


def _warm_up(kin: Kinematics, q) -> None:
    """First-call costs paid before the link connects (the kernels the limiter runs, pinocchio): between a robot's first
    state and the first command nothing may take long (an FR3's reflex comes at 20 ms without a command)."""
    from gac_runtime.core import kernels

    kernels.compile_all()
    kin.forward(np.asarray(q, dtype=float))


def _hold(robot: Robot, state, n: int, timeout_s: float):
    """Answer n statuses with zero velocity; the states read."""
    out = []
    for _ in range(n):
        robot.send_velocity(state.seq, np.zeros(robot.qdot_max.shape))
        state = robot.read_state(timeout_s)
        if state is None:
            raise RobotError("the robot stopped sending its status")
        if state.status.stopped:
            raise RobotError(f"the robot stopped: {state.status.stop.value} {state.status.detail}")
        out.append(state)
    return out


def teach_hole(robot: Robot, kin: Kinematics, base: TaskConfig, depth_m: float, samples: int = 25, timeout_s: float = 0.5,
               name: str | None = None) -> tuple[TaskConfig, dict]:
    """The task ``base`` with its hole where the peg is held now: tip ``depth_m`` into the hole, on its axis."""
    _warm_up(kin, kin.robot.q_home)
    state = robot.connect()
    try:
        states = _hold(robot, state, samples, timeout_s)
    finally:
        robot.stop()
        robot.disconnect()
    q = np.mean([s.q for s in states], axis=0)
    g = kin.forward(q)  # the peg tip
    R_goal = base.goal.matrix()[:3, :3]  # the tool's orientation in the hole frame at the goal
    tip_in_hole = G.make_pose(R_goal, [0.0, 0.0, -depth_m])
    hole = g @ G.se3_inverse(tip_in_hole)
    rpy = np.rad2deg(G.rpy_from_rotation(hole[:3, :3]))
    pose = PoseConfig(tuple(round(float(v), 6) for v in hole[:3, 3]), tuple(round(float(v), 4) for v in rpy))
    spread = float(np.max(np.ptp([s.q for s in states], axis=0)))
    cfg = replace(base, name=name or f"{base.name}_taught", hole=replace(base.hole, pose=pose, placement=None))
    info = {"q_deg": np.rad2deg(q).round(4).tolist(), "tool_position_m": g[:3, 3].round(6).tolist(), "samples": samples,
            "joint_spread_rad": spread}
    log.info("teach_done", hole_position=list(pose.position), hole_rpy_deg=list(pose.rpy_deg), **info)
    return cfg, info


# the wrist's turns of the calibration, in units of the spread: (forearm roll, wrist pitch, flange roll)
WRIST_TURNS = np.array([(0, 0, 0), (0, 1, 0), (0, -1, 0), (1.5, 0, 0), (-1.5, 0, 0), (1.5, 1, 2), (-1.5, -1, -2)])


def calibration_poses(q_home, spread_deg: float = 40.0, q_min=None, q_max=None) -> list[np.ndarray]:
    """Wrist poses about home that turn the sensor through gravity: the wrist's three joints (the last three of any arm:
    J4-J6 of the LR Mate, J5-J7 of the FR3), its pitch and its two rolls tilted. A pose beyond the joint limits
    ``q_min``/``q_max`` is refused before anything moves (UsageError naming the joint and a spread that fits)."""
    q0 = np.asarray(q_home, dtype=float)
    turns = np.hstack([np.zeros((len(WRIST_TURNS), len(q0) - 3)), WRIST_TURNS])  # per pose, per joint
    poses = [q0 + np.deg2rad(spread_deg) * t for t in turns]
    if q_min is not None and q_max is not None:
        lo, hi = np.asarray(q_min, dtype=float), np.asarray(q_max, dtype=float)
        for q in poses:
            bad = np.flatnonzero((q < lo) | (q > hi))
            if bad.size:
                j = int(bad[0])
                fits = np.rad2deg(min(q0[j] - lo[j], hi[j] - q0[j])) / np.abs(turns[:, j]).max()
                raise UsageError(f"--spread-deg {spread_deg:g}: a calibration pose puts J{j + 1} at "
                                 f"{np.rad2deg(q[j]):.1f} deg, beyond its limits [{np.rad2deg(lo[j]):.1f}, "
                                 f"{np.rad2deg(hi[j]):.1f}] deg; at most {max(0.0, np.floor(fits)):g} fits this arm's home")
    return poses


def _move(robot: Robot, state, q_target, v_max, tolerance_rad: float, timeout_s: float, max_ticks: int):
    for _ in range(max_ticks):
        if arrived(state.q, q_target, tolerance_rad, robot.limiter):
            return state
        robot.send_velocity(state.seq, joint_move_velocity(state.q, q_target, v_max))
        state = robot.read_state(timeout_s)
        if state is None:
            raise RobotError("the robot stopped sending its status")
        if state.status.stopped:
            raise RobotError(f"the robot stopped: {state.status.stop.value} {state.status.detail}")
    raise RobotError(f"the arm did not reach a calibration pose within {max_ticks} cycles")


def identify_tool(rotations: list[np.ndarray], wrenches: list[np.ndarray], gravity=(0.0, 0.0, -9.81)) -> dict:
    """Least squares on raw readings at rest: f = b_f + m R_ws^T g, tau = b_tau + c x f_weight (two linear steps)."""
    gw = np.asarray(gravity, dtype=float)
    A = np.vstack([np.hstack([np.eye(3), (R.T @ gw)[:, None]]) for R in rotations])
    y = np.concatenate([w[:3] for w in wrenches])
    x = np.linalg.lstsq(A, y, rcond=None)[0]
    b_f, m = x[:3], float(x[3])
    rows, rhs = [], []
    for R, w in zip(rotations, wrenches):
        f = m * (R.T @ gw)
        rows.append(np.hstack([np.eye(3), -G.hat(f)]))  # c x f = -f x c
        rhs.append(w[3:])
    z = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    res_f = float(np.linalg.norm(A @ x - y) / np.sqrt(len(y)))
    res_t = float(np.linalg.norm(np.vstack(rows) @ z - np.concatenate(rhs)) / np.sqrt(len(rhs) * 3))
    return {"tool_mass_kg": m, "tool_com_m": z[3:].tolist(), "bias": np.concatenate([b_f, z[:3]]).tolist(),
            "residual_force_n": res_f, "residual_torque_nm": res_t}


def calibrate_tool(robot: Robot, kin: Kinematics, ft: FtProcessor, poses: list[np.ndarray], samples: int = 30,
                   speed_scale: float = 0.2, timeout_s: float = 0.5) -> dict:
    """Visit each pose, average the raw F/T reading at rest, identify mass, centre of mass and bias."""
    _warm_up(kin, poses[0])
    state = robot.connect()
    rotations, wrenches = [], []
    try:
        for q in poses:
            state = _move(robot, state, q, robot.qdot_max * speed_scale, 1e-3, timeout_s, 20_000)
            held = _hold(robot, state, samples, timeout_s)
            state = held[-1]
            q_mean = np.mean([s.q for s in held], axis=0)
            g = kin.forward(q_mean)
            rotations.append(g[:3, :3] @ ft.sensor_T_tool[:3, :3].T)  # R_ws = R_wt R_ts
            wrenches.append(np.mean([s.wrench for s in held], axis=0))
    finally:
        robot.stop()
        robot.disconnect()
    out = identify_tool(rotations, wrenches, ft.cfg.gravity)
    out["poses"] = len(poses)
    log.info("ft_calibrated", **{k: v for k, v in out.items() if k != "bias"})
    return out
