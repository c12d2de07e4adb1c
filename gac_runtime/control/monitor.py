"""The task monitor: success (inserted deep enough, close enough to the axis, long enough), stuck, time limit."""

from __future__ import annotations

import math

import numpy as np

from gac_runtime.control.task import Task


class TaskMonitor:
    """Decides, from the tool pose over the episode, whether the task is done, stuck or out of time."""

    def __init__(self, task: Task, dt: float):
        self.task = task
        self.dt = dt
        self.message = ""
        self.reset()

    def reset(self) -> None:
        self.inside_since: float | None = None
        self.still_since: float | None = None
        self.last_p: np.ndarray | None = None

    def succeeded(self, depth: float, lateral: float, t: float) -> bool:
        """The success test at control time t (the tip must stay inside for ``success.hold_s``)."""
        if not self.task.inside(depth, lateral):
            self.inside_since = None
            return False
        if self.inside_since is None:
            self.inside_since = t
        if t - self.inside_since >= self.task.cfg.success.hold_s:
            self.success_message(depth, lateral)
            return True
        return False

    def success_message(self, depth: float, lateral: float) -> str:
        """The success's ``message`` (set and returned)."""
        self.message = f"peg inserted {depth * 1e3:.1f} mm deep, {lateral * 1e3:.2f} mm off axis"
        return self.message

    def stuck(self, p: np.ndarray, t: float, depth: float) -> bool:
        """The tool moved slower than ``stuck.max_speed_m_s`` for ``stuck.duration_s``."""
        stuck_cfg = self.task.cfg.stuck
        last, self.last_p = self.last_p, p
        if last is None:
            return False
        if math.dist(p.tolist(), last.tolist()) / self.dt >= stuck_cfg.max_speed_m_s:  # (floats: np.linalg.norm's wrapper costs more)
            self.still_since = None
            return False
        if self.still_since is None:
            self.still_since = t
            return False
        if t - self.still_since >= stuck_cfg.duration_s:
            self.message = f"tool still for {stuck_cfg.duration_s:g} s at depth {depth * 1e3:.1f} mm"
            return True
        return False

    def out_of_time(self, t: float) -> bool:
        if t >= self.task.cfg.time_limit_s:
            self.message = f"time limit {self.task.cfg.time_limit_s:g} s reached"
            return True
        return False


def stall_reason(q: np.ndarray, J_b: np.ndarray | None, q_min: np.ndarray, q_max: np.ndarray, distance_m: float,
                 force_n: float, sigma_threshold: float = 0.02) -> str | None:
    """Why an episode that ran out of time, or stood still, made no progress; None when nothing explains it.

    In order: the arm at a singularity (the Jacobian's smallest singular value under the DLS threshold; its null
    direction names the joints, a wrist's or an elbow's), a joint at its limit (within 1 degree), or no progress far
    from the goal with no contact (more than 2 cm off, under 1 N)."""
    q = np.asarray(q, dtype=float)
    if J_b is not None:
        _, S, Vt = np.linalg.svd(J_b)
        if S[-1] < sigma_threshold:
            v = np.abs(Vt[-1])
            joints = [i for i in np.argsort(-v) if v[i] > 0.3 * v.max()]
            n = len(q)
            part = "wrist" if all(i >= n - 3 for i in joints) else "elbow" if all(1 <= i < n - 3 for i in joints) else "arm"
            where = ", ".join(f"J{i + 1} {np.degrees(q[i]):.1f} deg" for i in sorted(joints))
            return (f"singular {part}: the Jacobian's smallest singular value is {S[-1]:.3g} (under {sigma_threshold:g}); "
                    f"its null direction moves {where}")
    margin = np.radians(1.0)
    for i in range(len(q)):
        if q[i] - q_min[i] < margin or q_max[i] - q[i] < margin:
            return (f"J{i + 1} at its limit ({np.degrees(q[i]):.1f} deg, range [{np.degrees(q_min[i]):.0f}, "
                    f"{np.degrees(q_max[i]):.0f}])")
    if distance_m > 0.02 and force_n < 1.0:
        return f"no progress {distance_m * 1e3:.0f} mm from the goal, with no contact"
    return None
