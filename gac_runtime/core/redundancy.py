"""A redundant arm's null space: a posture held without disturbing the tool (more joints than the task's six).

Admittance: qdot = J^+ V + N k_v (q_0 - q), N = I - J^+ J, so J qdot = V: the tool moves as the law says.
Torque: T = J^T (...) + N^T (K_n (q_0 - q) - D_n qdot), N^T = I - J^T (J^T)^+ (franka_ros's cartesian impedance
example's null-space term), so the posture torque produces no wrench at the tool. q_0 is the configuration of the
episode's first control tick; J is J_b (J_s = blkdiag(R, R) J_b has the same null space).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NullSpaceParams:
    """Gains of the posture task in the null space."""

    velocity_gain: float = 1.0  # 1/s: an admittance law's posture velocity per rad of posture error
    stiffness: float = 10.0  # N m/rad: a torque law's posture stiffness
    damping: float | None = None  # N m s/rad; None: 2 sqrt(stiffness) (critical for a unit inertia)
    rcond: float = 1e-6  # singular values below rcond x the largest count as zero in the pseudo-inverse

    def __post_init__(self):
        for name in ("velocity_gain", "stiffness", "rcond"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {v}")
        if self.damping is not None and not (np.isfinite(self.damping) and self.damping >= 0.0):
            raise ValueError(f"damping: must be a finite number >= 0, got {self.damping}")


class NullSpace:
    """The posture term of one redundant arm; after ``reset()`` the next q it is given becomes the posture."""

    def __init__(self, n: int, qdot_max, params: NullSpaceParams = NullSpaceParams()):
        if n <= 6:
            raise ValueError(f"a null space needs more than 6 joints, got {n}")
        self.n = n
        self.params = params
        self.qdot_max = np.asarray(qdot_max, dtype=float)
        self.d = 2.0 * np.sqrt(params.stiffness) if params.damping is None else params.damping
        self.q_0: np.ndarray | None = None
        self._eye = np.eye(n)

    def reset(self, q_0=None) -> None:
        """Hold q_0 from now on (None: the q of the next call)."""
        self.q_0 = None if q_0 is None else np.array(q_0, dtype=float)

    def _posture_error(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if self.q_0 is None:
            self.q_0 = q.copy()
        return self.q_0 - q

    def projector(self, J: np.ndarray) -> np.ndarray:
        """N = I - J^+ J (n x n): joint motions that leave the tool's twist J qdot unchanged."""
        return self._eye - np.linalg.pinv(J, rcond=self.params.rcond) @ J

    def velocity(self, J: np.ndarray, q, qdot_task: np.ndarray) -> np.ndarray:
        """qdot_task + N k_v (q_0 - q), the posture part shrunk so that no joint exceeds qdot_max (eq. above)."""
        qdot_n = self.projector(J) @ (self.params.velocity_gain * self._posture_error(q))
        room = np.maximum(self.qdot_max - np.abs(qdot_task), 0.0)
        big = np.abs(qdot_n) > room
        if big.any():
            qdot_n = qdot_n * float(np.min(room[big] / np.abs(qdot_n[big])))
        return qdot_task + qdot_n

    def torque(self, J: np.ndarray, q, qdot) -> np.ndarray:
        """N^T (K_n (q_0 - q) - D_n qdot), N^T = I - J^T (J^T)^+ (eq. above)."""
        tau_0 = self.params.stiffness * self._posture_error(q) - self.d * np.asarray(qdot, dtype=float)
        return self.projector(J).T @ tau_0
