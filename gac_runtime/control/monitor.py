"""The task monitor: success (inserted deep enough, close enough to the axis, long enough), stuck, time limit."""

from __future__ import annotations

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
            self.message = f"peg inserted {depth * 1e3:.1f} mm deep, {lateral * 1e3:.2f} mm off axis"
            return True
        return False

    def stuck(self, p: np.ndarray, t: float, depth: float) -> bool:
        """The tool moved slower than ``stuck.max_speed_m_s`` for ``stuck.duration_s``."""
        stuck_cfg = self.task.cfg.stuck
        last, self.last_p = self.last_p, p
        if last is None:
            return False
        if np.linalg.norm(p - last) / self.dt >= stuck_cfg.max_speed_m_s:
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
