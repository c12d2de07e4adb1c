"""Point-to-point joint motion for set-up moves (episode resets, calibration poses), shaped by the robot's limiter."""

from __future__ import annotations

import numpy as np


def joint_move_velocity(q: np.ndarray, q_target: np.ndarray, v_max: np.ndarray, gain: float = 2.0) -> np.ndarray:
    """q̇ = gain (q_target - q), scaled uniformly into v_max (direction kept): a straight line in joint space.

    The robot link's ``JointLimiter`` turns the steps of this command into a jerk-limited motion.
    """
    qdot = gain * (np.asarray(q_target, dtype=float) - np.asarray(q, dtype=float))
    ratio = float(np.max(np.abs(qdot) / v_max))
    return qdot / ratio if ratio > 1.0 else qdot


def arrived(q: np.ndarray, q_target: np.ndarray, tolerance_rad: float, limiter) -> bool:
    """Within tolerance of the target on every joint, and the commanded stream (nearly) at rest."""
    close = float(np.max(np.abs(np.asarray(q_target) - np.asarray(q)))) < tolerance_rad
    return close and (limiter is None or limiter.at_rest or float(np.max(np.abs(limiter.v))) < 1e-3)
