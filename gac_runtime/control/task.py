"""Peg-in-hole tasks: hole pose, goal g_d relative to the hole, start randomization relative to the goal,
success test and time limit. Loaded from YAML under configs/tasks/ (or any path a user writes).

Frames: the hole frame has its origin at the centre of the entrance and z pointing out of the hole; the
goal and the start are tool-frame poses (peg tip, tool z along the peg, into the hole at the goal).
By Proposition 1 only the start relative to the goal needs randomizing: ``sample_start`` draws
g_start = g_d . offset . noise, never a different goal.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gac_runtime.common import resources
from gac_runtime.common.config import ConfigValueError, load
from gac_runtime.common.config import positive as _positive
from gac_runtime.control.schema import PoseConfig, Vec3
from gac_runtime.core import geometry as G


@dataclass(frozen=True)
class HoleGeometry:
    """Square hole for the 19 mm peg: inner side = peg side + 2 x clearance (paper's public simulation)."""

    peg_side: float = 0.019  # m
    clearance: float = 0.0005  # m per side
    depth: float = 0.020  # m
    wall: float = 0.030  # wall thickness, m
    bottom: float = 0.010  # bottom plate thickness, m
    friction: float = 0.8

    @property
    def side(self) -> float:
        return self.peg_side + 2.0 * self.clearance


@dataclass(frozen=True)
class HoleConfig:
    pose: PoseConfig  # hole frame in the world (robot base) frame
    clearance_m: float = 0.0005  # per side
    depth_m: float = 0.020

    def __post_init__(self):
        _positive("clearance_m", self.clearance_m)
        _positive("depth_m", self.depth_m)


@dataclass(frozen=True)
class StartConfig:
    """g_start = g_d . offset . noise; noise uniform in +-position_noise_m and +-rpy_noise_deg, goal frame."""

    offset: PoseConfig
    position_noise_m: Vec3 = (0.0, 0.0, 0.0)
    rpy_noise_deg: Vec3 = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if any(v < 0 for v in self.position_noise_m):
            raise ConfigValueError("position_noise_m", "must be >= 0")
        if any(v < 0 for v in self.rpy_noise_deg):
            raise ConfigValueError("rpy_noise_deg", "must be >= 0")


@dataclass(frozen=True)
class SuccessConfig:
    min_depth_m: float = 0.016  # peg tip at least this far into the hole, along the hole axis
    max_lateral_m: float = 0.001  # peg tip at most this far from the hole axis
    hold_s: float = 0.1  # both must hold this long

    def __post_init__(self):
        _positive("min_depth_m", self.min_depth_m)
        _positive("max_lateral_m", self.max_lateral_m)
        if self.hold_s < 0:
            raise ConfigValueError("hold_s", "must be >= 0")


@dataclass(frozen=True)
class StuckConfig:
    """Failure: the tool moved less than max_speed_m_s for duration_s (paper's code: 1e-5 for 3 s)."""

    max_speed_m_s: float = 1e-4
    duration_s: float = 3.0


@dataclass(frozen=True)
class TaskConfig:
    name: str
    hole: HoleConfig
    goal: PoseConfig  # g_d in the hole frame
    start: StartConfig
    time_limit_s: float = 15.0
    success: SuccessConfig = field(default_factory=SuccessConfig)
    stuck: StuckConfig = field(default_factory=StuckConfig)

    def __post_init__(self):
        _positive("time_limit_s", self.time_limit_s)
        hole = self.hole.pose.matrix()
        for what, depth in (("its bottom", self.hole.depth_m), ("its entrance", 0.0)):
            z = float((hole @ np.array([0.0, 0.0, -depth, 1.0]))[2])
            if z < 0.0:
                raise ConfigValueError("hole.pose", f"the hole's {what.split()[1]} is {-z * 1e3:.1f} mm below the floor (z = 0): "
                                                    "the arm cannot reach it")


class Task:
    """A loaded task with its poses computed once."""

    def __init__(self, cfg: TaskConfig, source: str = "<config>"):
        self.cfg = cfg
        self.source = source
        self.name = cfg.name
        self.hole_pose = cfg.hole.pose.matrix()
        self._hole_inv = G.se3_inverse(self.hole_pose)
        self.g_d = self.hole_pose @ cfg.goal.matrix()
        self.hole_geometry = HoleGeometry(clearance=cfg.hole.clearance_m, depth=cfg.hole.depth_m)

    def sample_start(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """A start tool pose: g_d . offset . uniform noise (position, then roll/pitch/yaw), in the goal frame."""
        s = self.cfg.start
        noise = np.eye(4)
        if rng is not None:
            dp = rng.uniform(-1.0, 1.0, 3) * np.asarray(s.position_noise_m)
            r, p, y = np.deg2rad(rng.uniform(-1.0, 1.0, 3) * np.asarray(s.rpy_noise_deg))
            noise = G.make_pose(G.rotation_rpy(r, p, y), dp)
        return self.g_d @ s.offset.matrix() @ noise

    def insertion(self, g: np.ndarray) -> tuple[float, float]:
        """(depth, lateral) of the tool point in the hole frame: depth > 0 inside the hole, m."""
        p = self._hole_inv[:3, :3] @ g[:3, 3] + self._hole_inv[:3, 3]
        return float(-p[2]), float(np.hypot(p[0], p[1]))

    def inside(self, depth: float, lateral: float) -> bool:
        """The success test on an already computed (depth, lateral)."""
        return depth >= self.cfg.success.min_depth_m and lateral <= self.cfg.success.max_lateral_m

    def inserted(self, g: np.ndarray) -> bool:
        return self.inside(*self.insertion(g))


def load_task(name_or_path: str | Path) -> Task:
    """A task by shipped name (configs/tasks/NAME.yaml) or by path to a YAML file."""
    p = resources.task_path(name_or_path)
    return Task(load(p, TaskConfig), str(p))


shipped_tasks = resources.shipped_tasks


def sample_start_configuration(kin, task: Task, rng: np.random.Generator, q_home, tries: int = 20) -> np.ndarray:
    """Joint angles of a start pose drawn from the task (g_d . offset . noise), by IK from the goal's configuration.

    Redraws up to ``tries`` times when a draw is out of reach; IKError when the goal itself is.
    """
    from gac_runtime.common.errors import IKError

    q_goal = kin.inverse(task.g_d, np.asarray(q_home, dtype=float))
    for _ in range(tries):
        try:
            return kin.inverse(task.sample_start(rng), q_goal)
        except IKError:
            continue
    raise IKError(f"task {task.name}: {tries} start poses drawn, none within reach")
