"""`gac freespace`: closed loops of the chosen admittance law on the MuJoCo arm, start -> goal.

It runs the task once as configured, then once more with the whole task (goal and start) left-transformed
by g_l (a rotation about the goal point, like a tilted hole), and compares the two e_G trajectories: by
Lemma 1 they coincide for the geometric law, while the Cartesian law with anisotropic gains departs.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from gac_runtime.core import geometry as G
from gac_runtime.common.errors import UsageError
from gac_runtime.core.laws import AdmittanceLaw, make_law
from gac_runtime.core.redundancy import NullSpace
from gac_runtime.model.kinematics import Kinematics
from gac_runtime.common.log import get_logger
from gac_runtime.emulator.physics import ArmPhysics
from gac_runtime.model.registry import get_robot
from gac_runtime.common.config import ConfigValueError
from gac_runtime.common.config import positive as _positive
from gac_runtime.control.schema import ControllerConfig, FixedGainsConfig, PoseConfig, RobotConfig

log = get_logger(__name__)


@dataclass(frozen=True)
class DemoConfig:
    """`gac demo`: an in-process closed loop of the arm in MuJoCo, free space, start -> goal."""

    robot: RobotConfig
    controller: ControllerConfig
    gains: FixedGainsConfig
    goal: PoseConfig  # goal g_d relative to the tool pose at the robot's home configuration
    start: PoseConfig  # start relative to the goal, in the goal frame (Proposition 1)
    duration_s: float
    # left transformation g_l applied to the whole task for a second run (rotation about the goal point,
    # then this translation); null = run the task once
    transform: PoseConfig | None = None
    tolerance_m: float = 1e-3
    tolerance_rad: float = 1e-2
    # the transformed run passes when its e_G stays this close to the task's at every tick (the law is left-invariant;
    # the arm is not quite: its joint-speed scaling and DLS act in joint space, ~6e-4 on the shipped transform)
    invariance_tolerance: float = 1e-3
    physics_timestep_s: float = 0.001

    def __post_init__(self):
        _positive("duration_s", self.duration_s)
        _positive("tolerance_m", self.tolerance_m)
        _positive("tolerance_rad", self.tolerance_rad)
        _positive("invariance_tolerance", self.invariance_tolerance)
        _positive("physics_timestep_s", self.physics_timestep_s)
        ratio = self.controller.period_s / self.physics_timestep_s
        if abs(ratio - round(ratio)) > 1e-9:
            raise ConfigValueError(
                "physics_timestep_s", f"controller.period_s ({self.controller.period_s}) must be a whole multiple of it"
            )


@dataclass
class Progress:
    run: str  # "task" or "transformed"
    t: float
    err_p: float  # |p - p_d|, m
    err_r: float  # rotation angle between R and R_d, rad
    scale: float  # joint-speed scaling of the last command


@dataclass
class RunResult:
    converged: bool
    t_converged: float | None  # first time both errors stayed inside tolerance to the end
    err_p: float
    err_r: float
    ticks: int
    wall_s: float
    tick_compute_us: dict[str, float]
    e_G: np.ndarray = field(repr=False)  # (ticks, 6) GCEV trajectory

    def to_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k != "e_G"}


@dataclass
class DemoResult:
    law: str
    task: RunResult
    transformed: RunResult | None
    transform_rpy_deg: tuple[float, float, float] | None
    max_gcev_difference: float | None  # max over ticks of |e_G(task) - e_G(transformed)|
    invariance_tolerance: float = 1e-3

    @property
    def converged(self) -> bool:
        return self.task.converged and (self.transformed is None or self.transformed.converged)

    @property
    def invariant(self) -> bool | None:
        """The transformed run's e_G within ``invariance_tolerance`` of the task's (None: no transformed run)."""
        return None if self.max_gcev_difference is None else self.max_gcev_difference <= self.invariance_tolerance

    @property
    def passed(self) -> bool:
        return self.converged and self.invariant is not False

    def to_dict(self) -> dict:
        return {
            "law": self.law,
            "converged": self.converged,
            "invariant": self.invariant,
            "invariance_tolerance": self.invariance_tolerance,
            "passed": self.passed,
            "task": self.task.to_dict(),
            "transformed": None if self.transformed is None else self.transformed.to_dict(),
            "transform_rpy_deg": self.transform_rpy_deg,
            "max_gcev_difference": self.max_gcev_difference,
        }


def _percentiles(samples_ns: np.ndarray) -> dict[str, float]:
    us = samples_ns / 1e3
    return {"p50": float(np.percentile(us, 50)), "p99": float(np.percentile(us, 99)), "max": float(us.max())}


def run_episode(
    kin: Kinematics,
    phys: ArmPhysics,
    law: AdmittanceLaw,
    g_d: np.ndarray,
    g_start: np.ndarray,
    k: np.ndarray,
    d: np.ndarray,
    cfg: DemoConfig,
    progress: Callable[[Progress], None] | None = None,
    run: str = "task",
    every_s: float = 0.5,
    null_space: NullSpace | None = None,
) -> RunResult:
    """One closed loop from g_start to g_d with fixed gains, free space (a redundant arm holding its start posture)."""
    dt = cfg.controller.period_s
    phys.reset(kin.inverse(g_start, phys.robot.q_home))
    law.reset()
    if null_space is not None:
        null_space.reset()
    n = int(round(cfg.duration_s / dt))
    every = max(1, int(round(every_s / dt)))
    compute_ns = np.empty(n, dtype=np.int64)
    e_G = np.empty((n, 6))
    inside_since: float | None = None
    zero = np.zeros(6)
    wall0 = time.perf_counter()
    for i in range(n):
        t0 = time.perf_counter_ns()
        kin.update(phys.q)
        g = kin.pose()
        J_b = kin.jacobian_body()
        out = law.step(g, g_d, J_b, zero, k, d)
        qdot = out.qdot if null_space is None else null_space.velocity(J_b, phys.q_view, out.qdot)
        compute_ns[i] = time.perf_counter_ns() - t0
        phys.step(qdot, dt)
        e_G[i] = G.gcev(g, g_d, check=False)
        err_p = float(np.linalg.norm(g[:3, 3] - g_d[:3, 3]))
        err_r = G.rotation_angle(g_d[:3, :3].T @ g[:3, :3])
        inside = err_p <= cfg.tolerance_m and err_r <= cfg.tolerance_rad
        if inside and inside_since is None:
            inside_since = i * dt
        elif not inside:
            inside_since = None
        if progress is not None and i % every == 0:
            progress(Progress(run, i * dt, err_p, err_r, out.scale))
    wall = time.perf_counter() - wall0
    g = kin.forward(phys.q)
    err_p = float(np.linalg.norm(g[:3, 3] - g_d[:3, 3]))
    err_r = G.rotation_angle(g_d[:3, :3].T @ g[:3, :3])
    return RunResult(
        converged=err_p <= cfg.tolerance_m and err_r <= cfg.tolerance_rad,
        t_converged=inside_since,
        err_p=err_p,
        err_r=err_r,
        ticks=n,
        wall_s=wall,
        tick_compute_us=_percentiles(compute_ns),
        e_G=e_G,
    )


def run_demo(cfg: DemoConfig, progress: Callable[[Progress], None] | None = None) -> DemoResult:
    if cfg.controller.law not in ("gac", "cac"):
        raise UsageError(f"controller.law: gac freespace runs the admittance laws (gac, cac) on the velocity-servoed arm, "
                         f"got {cfg.controller.law!r} (the torque laws run with gac run --law gic|cic --actuation torque)")
    robot = get_robot(cfg.robot.model)
    flange_T_tool = None if cfg.robot.tool is None else cfg.robot.tool.matrix()
    kin = Kinematics(robot, flange_T_tool)
    phys = ArmPhysics(robot, flange_T_tool, timestep=cfg.physics_timestep_s)
    c = cfg.controller
    mapping = c.mapping.mapping()
    k = cfg.gains.stiffness(mapping)
    d = mapping.damping(k)
    qdot_max = np.array(robot.qdot_max) * c.joint_speed_scale
    law = make_law(c.law, c.inertia, c.period_s, qdot_max, c.dls.params())
    ns = NullSpace(robot.dof, qdot_max, c.null_space.params()) if robot.dof > 6 else None

    g_d = kin.forward(robot.q_home) @ cfg.goal.matrix()
    g_start = g_d @ cfg.start.matrix()
    log.info("demo_start", law=c.law, period_s=c.period_s, stiffness=np.round(k, 2).tolist())
    task = run_episode(kin, phys, law, g_d, g_start, k, d, cfg, progress, "task", null_space=ns)
    log.info("demo_run_done", run="task", converged=task.converged, err_p_m=task.err_p, err_r_rad=task.err_r)

    transformed = diff = None
    if cfg.transform is not None:
        # g_l: the configured rotation about the goal point (the hole tilted about its own origin)
        r, p, y = np.deg2rad(cfg.transform.rpy_deg)
        R_l = G.rotation_rpy(r, p, y)
        g_l = G.make_pose(R_l, g_d[:3, 3] - R_l @ g_d[:3, 3] + np.asarray(cfg.transform.position))
        transformed = run_episode(kin, phys, law, g_l @ g_d, g_l @ g_start, k, d, cfg, progress, "transformed", null_space=ns)
        diff = float(np.abs(transformed.e_G - task.e_G).max())
        log.info("demo_run_done", run="transformed", converged=transformed.converged, max_gcev_difference=diff)
    return DemoResult(
        law=c.law,
        task=task,
        transformed=transformed,
        transform_rpy_deg=None if cfg.transform is None else cfg.transform.rpy_deg,
        max_gcev_difference=diff,
        invariance_tolerance=cfg.invariance_tolerance,
    )
