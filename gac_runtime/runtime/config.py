"""``RunConfig``: what configs/runtime.yaml may say, and ``load_run_config`` (file + flags + ``--set`` overrides)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from gac_runtime.common import resources
from gac_runtime.common.config import ConfigValueError, Override, load_with
from gac_runtime.common.realtime import RealtimeConfig
from gac_runtime.control import ceilings
from gac_runtime.control.arbiter import GainChannelConfig
from gac_runtime.control.ft import FtConfig
from gac_runtime.control.gain_source import PhaseConfig
from gac_runtime.control.safety import SafetyConfig
from gac_runtime.control.schema import ControllerConfig, RobotConfig
from gac_runtime.robots.netft.config import FtLinkConfig
from gac_runtime.model.registry import ROBOTS, get_robot
from gac_runtime.robots.registry import get_link
from gac_runtime.robots.sim.config import SimRobotConfig
from gac_runtime.robots.stream_motion.config import StreamMotionConfig
from gac_runtime.robots.franka.config import FrankaConfig
from gac_runtime.robots.ur.config import UrConfig
from gac_runtime.robots.gac.config import GacRobotConfig


@dataclass(frozen=True)
class LinkConfig:
    """The robot link and the F/T source. ``kind``: a link of robots/registry.py (gac, stream-motion, sim; ``udp`` is
    gac's old name); one section of settings per link kind (a new link adds its own here and registers it)."""

    KEY_ALIASES = {"udp": "gac"}  # the gac link's section was called udp until 0.2: still read

    kind: str
    gac: GacRobotConfig = field(default_factory=GacRobotConfig)  # the gac link's settings
    stream_motion: StreamMotionConfig = field(default_factory=StreamMotionConfig)
    sim: SimRobotConfig = field(default_factory=SimRobotConfig)
    franka: FrankaConfig = field(default_factory=FrankaConfig)  # an FR3 over FCI (pylibfranka)
    ur: UrConfig = field(default_factory=UrConfig)  # a UR e-Series over RTDE (ur_rtde)
    ft: FtLinkConfig = field(default_factory=FtLinkConfig)  # where the wrench comes from (the ft: section processes it)

    def __post_init__(self):
        link = get_link(self.kind)  # ConfigValueError("kind", ...) naming the known links
        object.__setattr__(self, "kind", link.name)  # an old spelling reads as today's
        if self.ft.source not in link.ft_sources:
            why = {"status": "'status' is the force block of a Stream Motion v4 status",
                   "robot": "'robot' is the wrench the robot's own state carries (the gac protocol's, the in-process "
                            "robot's, an FR3's estimate)"}
            raise ConfigValueError("ft.source", f"{why.get(self.ft.source, repr(self.ft.source))}; link {link.name} takes "
                                                f"{', '.join(repr(s) for s in link.ft_sources)}")


@dataclass(frozen=True)
class LoopConfig:
    """The loop's timing; its period is ``controller.period_s`` (the law's dt, the robot's cycle)."""

    pacing: Literal["fixed_rate", "robot"] = "fixed_rate"
    spin_s: float = 0.0003  # spin this long before each deadline instead of sleeping
    rehearse_s: float = 0.0012  # robot pacing: this long before a status is due, run the tick's code once (warm caches); 0: off
    rehearse_repeat: bool = False  # with rehearse_s: rehearse again and again until the status comes (a core kept busy)
    stale_ticks: int = 10  # this many ticks without a new status -> zero velocity, fault
    taken_window: int = 25  # over the last this many commands whose fate the controller reported ...
    max_not_taken: int = 12  # ... more than this many not taken (late, lost) -> zero velocity, fault (link_degraded)
    disable_gc: bool = True  # keep the garbage collector out of the loop
    progress_s: float = 0.5  # progress callback interval
    realtime: RealtimeConfig = field(default_factory=RealtimeConfig)  # SCHED_FIFO, CPU affinity, locked memory (gac run --rt)

    def __post_init__(self):
        if not 0 <= self.spin_s < 0.1:
            raise ConfigValueError("spin_s", f"must be in [0, 0.1) s, got {self.spin_s}")
        if not 0 <= self.rehearse_s < 0.1:
            raise ConfigValueError("rehearse_s", f"must be in [0, 0.1) s, got {self.rehearse_s}")
        if self.rehearse_repeat and not self.rehearse_s:
            raise ConfigValueError("rehearse_repeat", "rehearses from loop.rehearse_s before each status: set rehearse_s "
                                                      "> 0 (e.g. 0.0012), or leave rehearse_repeat false")
        if self.stale_ticks < 1:
            raise ConfigValueError("stale_ticks", f"must be >= 1, got {self.stale_ticks}")
        if not 1 <= self.taken_window <= 100_000:
            raise ConfigValueError("taken_window", f"must be in [1, 100000] commands, got {self.taken_window}")
        if not 0 <= self.max_not_taken < self.taken_window:
            raise ConfigValueError("max_not_taken", f"must be in [0, taken_window) = [0, {self.taken_window}), got "
                                                    f"{self.max_not_taken}")
        if not self.progress_s > 0:
            raise ConfigValueError("progress_s", f"must be > 0, got {self.progress_s}")


@dataclass(frozen=True)
class PolicyConfig:
    """A learned gain schedule as the base gain source (instead of ``schedule``)."""

    checkpoint: str | None = None  # path of a `gac train` checkpoint; null: use the phase schedule
    input: Literal["gcev", "cev"] = "gcev"  # what this runtime feeds the policy; must match the checkpoint


@dataclass(frozen=True)
class RecordConfig:
    """Demonstration recording: one file per episode under ``dir``."""

    dir: str | None = None  # null: no recording
    auto: bool = False  # record every episode from its first control tick (collection); else on RECORD_START
    flush_s: float = 0.1  # fsync at least this often (<= 0.1 s)

    def __post_init__(self):
        if not 0 < self.flush_s <= 0.1:
            raise ConfigValueError("flush_s", f"must be in (0, 0.1] s, got {self.flush_s}")


@dataclass(frozen=True)
class EpisodeConfig:
    """How an episode begins. reset: none (the robot is where it should be: an emulator places it) or move (a real
    arm: retract along the insertion axis, then a jerk-limited joint motion to the episode's start pose)."""

    reset: Literal["none", "move"] = "none"
    seed: int = 0  # reset move: episode i starts from a pose drawn with (seed, i), as the emulator draws them
    # a task's hole.pose_error: episode i's is drawn with (seed, i, 2) for training data, (seed, i, 3) for tests
    seed_stream: Literal["train", "test"] = "train"
    retract_m: float = 0.05  # back along the tool axis first (out of the hole)
    retract_speed_m_s: float = 0.02
    move_speed_scale: float = 0.2  # of the joint speed limits in force
    tolerance_rad: float = 1e-3  # every joint this close to the start pose, at rest: the episode begins
    timeout_s: float = 30.0
    # operator-paced: each episode holds still at its start pose until the operator starts it (RECORD_START: the
    # tuner's space bar), however long that takes; the gain channel must be on
    paced: bool = False

    def __post_init__(self):
        for name in ("retract_speed_m_s", "move_speed_scale", "tolerance_rad", "timeout_s"):
            if not getattr(self, name) > 0:
                raise ConfigValueError(name, f"must be > 0, got {getattr(self, name)}")
        if not 0 <= self.retract_m <= 0.3:
            raise ConfigValueError("retract_m", f"must be in [0, 0.3] m, got {self.retract_m}")
        if self.move_speed_scale > 1:
            raise ConfigValueError("move_speed_scale", f"must be <= 1, got {self.move_speed_scale}")


@dataclass(frozen=True)
class RunConfig:
    robot: RobotConfig
    link: LinkConfig
    task: str  # shipped task name or path to a task YAML
    controller: ControllerConfig
    loop: LoopConfig
    ft: FtConfig
    schedule: tuple[PhaseConfig, ...]
    # an arm's own schedule, for its robot.model (out of the hash: a dict has none; equality still compares it)
    robot_schedules: dict[str, tuple[PhaseConfig, ...]] = field(default_factory=dict, hash=False)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    gain_channel: GainChannelConfig = field(default_factory=GainChannelConfig)
    record: RecordConfig = field(default_factory=RecordConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)

    def __post_init__(self):
        if not self.schedule:
            raise ConfigValueError("schedule", "needs at least one phase")
        for model, phases in self.robot_schedules.items():
            if model not in ROBOTS:
                raise ConfigValueError(f"robot_schedules.{model}", f"no arm of that name; the arms: {', '.join(sorted(ROBOTS))}")
            if not phases:
                raise ConfigValueError(f"robot_schedules.{model}", "needs at least one phase")
        if self.loop.spin_s >= self.controller.period_s:
            raise ConfigValueError("loop.spin_s", f"must be below controller.period_s ({self.controller.period_s}), "
                                                  f"got {self.loop.spin_s}")
        ceilings.check("safety.max_force_n", self.safety.max_force_n, "force_simulated" if self.link.kind == "sim" else "force")
        try:
            get_link(self.link.kind).check_arm(get_robot(self.robot.model))  # the link's wire carries this arm's joints
        except ConfigValueError as e:
            raise ConfigValueError("robot.model", e.message) from None
        c = ceilings.CEILINGS["stale_time"]
        if self.loop.stale_ticks * self.controller.period_s > c.limit:
            raise ConfigValueError("loop.stale_ticks", f"{self.loop.stale_ticks} ticks of {self.controller.period_s:g} s "
                                                       f"are {self.loop.stale_ticks * self.controller.period_s:g} s, over "
                                                       f"the hard ceiling {c.limit:g} s ({c.why})")
        self._check_gain_bounds_stable()

    def phase_schedule(self) -> tuple[PhaseConfig, ...]:
        """The phases this run's arm follows: its own under ``robot_schedules``, else ``schedule``."""
        return self.robot_schedules.get(self.robot.model, self.schedule)

    def _check_gain_bounds_stable(self) -> None:
        """Every gain the channel may apply keeps the admittance law's discrete update stable (M, K, K_d, dt): the
        bounds' top with the mapping's damping rule, and the whole box of a damping override."""
        c = self.controller
        if c.law in ("gic", "cic"):
            return  # no admittance integrator: the arm's own inertia integrates the torque
        b, dt = self.gain_channel.bounds, c.period_s
        factor = c.mapping.mapping().damping_factor
        k_lo, k_hi = b.k_min(), b.k_max()
        for i, m in enumerate(c.inertia):
            axis = "xyz"[i % 3] + (" (translation)" if i < 3 else " (rotation)")
            key, j = ("kp_max", i) if i < 3 else ("kr_max", i - 3)
            kind = "stiffness_translation" if i < 3 else "stiffness_rotation"
            k_stable = ceilings.max_stable_stiffness(m, dt, factor)
            if k_hi[i] > k_stable:
                ceil = ceilings.CEILINGS[kind]
                raise ConfigValueError(
                    f"gain_channel.bounds.{key}",
                    f"{k_hi[i]:g} {ceil.unit} on axis {axis} is over {k_stable:.4g}, the stiffest the law is stable at (M "
                    f"{m:g}, K_d = {factor:g} sqrt(k), dt {dt:g} s), and its hard ceiling is {ceil.limit:g}: lower "
                    f"{key}[{j}], raise controller.inertia[{i}] or shorten controller.period_s")
            bad = ceilings.unstable_pair(m, dt, (k_lo[i], k_hi[i]), (b.kd_min[i], b.kd_max[i]))
            if bad is not None:
                k, d, rho = bad
                raise ConfigValueError(
                    "gain_channel.bounds.kd_max",
                    f"a damping override of {d:.4g} with k {k:.4g} on axis {axis} makes the law unstable (spectral radius "
                    f"{rho:.3f} >= 1 at M {m:g}, dt {dt:g} s): keep kd_max[{i}] below about {2 * m / dt * 0.9:.3g}")


TORQUE_PERIOD_S = 0.002  # the paper's simulation: torque control and policy at 500 Hz


def torque_overrides(period_s: float = TORQUE_PERIOD_S) -> dict:
    """The overrides that put a run on the in-process torque-driven arm (laws gic / cic) at ``period_s``, with the
    link's stale limit kept at 80 ms."""
    return {"link.kind": "sim", "link.sim.emulator.actuation": "torque", "controller.period_s": period_s,
            "loop.stale_ticks": int(round(0.08 / period_s))}


def in_process_overrides(law: str, period_s: float) -> dict:
    """The in-process arm at ``period_s``: torque-driven for a torque law (``torque_overrides``), velocity-servoed for an
    admittance law, the link's stale limit kept at 80 ms either way."""
    if law in ("gic", "cic"):
        return torque_overrides(period_s)
    return {"link.kind": "sim", "controller.period_s": period_s, "loop.stale_ticks": int(round(0.08 / period_s))}


def load_run_config(path: str | Path | None = None, overrides: Sequence[Override] | Mapping[str, Any] = (), *,
                    task: str | None = None) -> RunConfig:
    """The run config from ``path`` (default: the shipped runtime.yaml) with overrides, checked as one file.

    ``overrides``: ``Override``s (what flags and ``--set`` give) or a mapping of dotted keys to values,
    e.g. ``load_run_config(task="case1", overrides={"controller.law": "cac"})``.
    """
    if isinstance(overrides, Mapping):
        overrides = [Override(k, v, k) for k, v in overrides.items()]
    overrides = list(overrides)
    if task is not None:
        overrides.insert(0, Override("task", task, "task"))
    return load_with(path or resources.config_path("runtime.yaml"), RunConfig, overrides)
