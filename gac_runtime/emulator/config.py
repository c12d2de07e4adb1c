"""The emulated controller's settings (no MuJoCo here: the runtime's in-process link config reads them)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

from gac_runtime.common.config import ConfigValueError
from gac_runtime.common.config import positive as _positive
from gac_runtime.control.schema import Vec6


@dataclass(frozen=True)
class FtSensorConfig:
    """What the emulated F/T sensor adds to the true load: a constant bias and white noise."""

    bias: Vec6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # N x3, N m x3
    noise_force_n: float = 0.0  # standard deviation
    noise_torque_nm: float = 0.0

    def __post_init__(self):
        if self.noise_force_n < 0 or self.noise_torque_nm < 0:
            raise ConfigValueError("noise_force_n", "noise must be >= 0")


ACTUATIONS = ("velocity", "torque")


@dataclass(frozen=True)
class TorqueDriveConfig:
    """The joints of the torque-driven arm (``actuation: torque``): armature, joint damping, torque and torque-rate
    limits, one value per joint; null (the default) takes the robot description's (``model.description.TorqueDrive``:
    for the LR Mate the paper code's armature and damping and assumed limits, for the FR3 Franka's published ones)."""

    armature: tuple[float, ...] | None = None  # kg m^2
    damping: tuple[float, ...] | None = None  # N m s/rad
    tau_max: tuple[float, ...] | None = None  # N m: a command beyond it is an alarm
    tau_rate_max: tuple[float, ...] | None = None  # N m/s: a torque step beyond it is an alarm
    brake_hz: float = 5.0  # a stop holds the joints with gravity compensation and a critically damped hold this stiff

    def __post_init__(self):
        for name in ("armature", "tau_max", "tau_rate_max"):
            if getattr(self, name) is not None:
                _positive(name, getattr(self, name))
        if self.damping is not None and any(v < 0 for v in self.damping):
            raise ConfigValueError("damping", f"must be >= 0, got {self.damping}")
        _positive("brake_hz", self.brake_hz)

    def for_robot(self, robot) -> TorqueDriveConfig:
        """Every field set: the unset ones from ``robot.torque`` (a RobotDescription's), each with one value a joint."""
        d = robot.torque
        out = replace(self, **{k: tuple(getattr(d, k)) for k in ("armature", "damping", "tau_max", "tau_rate_max")
                               if getattr(self, k) is None})
        for k in ("armature", "damping", "tau_max", "tau_rate_max"):
            if len(getattr(out, k)) != robot.dof:
                raise ConfigValueError(k, f"{robot.name} has {robot.dof} joints, got {len(getattr(out, k))} values")
        return out


@dataclass(frozen=True)
class EmulatorConfig:
    cycle_s: float = 0.008  # the robot's cycle (J519: 8 ms, or 4 ms)
    physics_timestep_s: float = 0.001
    watchdog_cycles: int = 10  # cycles without a valid command before a watchdog stop
    stop_decel_rad_s2: float = 40.0  # joint deceleration of a controlled stop
    force_limit_n: float = 200.0  # protective stop above this contact force
    lockstep_timeout_s: float = 1.0  # lockstep: no command for this long -> watchdog stop
    session_expiry_s: float = 2.0  # a stopped session without valid commands for this long ends (a lost STOP wedges nothing)
    reset: Literal["place", "move"] = "place"
    seed_stream: Literal["train", "test"] = "train"
    refuse_beyond_limits: bool = True  # a command implying an acceleration beyond the limits stops the arm (an alarm)  # start poses for collection, or a disjoint stream for evaluation  # a new session: place the arm at a sampled start, or leave it (move)
    ft: FtSensorConfig = field(default_factory=FtSensorConfig)
    # velocity: servoed joints take joint velocities (a J519 arm); torque: motors take joint torques, nothing
    # compensates gravity (the paper's simulated arm; laws gic / cic)
    actuation: Literal["velocity", "torque"] = "velocity"
    torque: TorqueDriveConfig = field(default_factory=TorqueDriveConfig)

    def __post_init__(self):
        _positive("cycle_s", self.cycle_s)
        _positive("physics_timestep_s", self.physics_timestep_s)
        _positive("stop_decel_rad_s2", self.stop_decel_rad_s2)
        _positive("force_limit_n", self.force_limit_n)
        _positive("lockstep_timeout_s", self.lockstep_timeout_s)
        _positive("session_expiry_s", self.session_expiry_s)
        if self.watchdog_cycles < 1:
            raise ConfigValueError("watchdog_cycles", f"must be >= 1, got {self.watchdog_cycles}")
        if not self.cycle_s <= 0.05:
            raise ConfigValueError("cycle_s", f"must be at most 0.05 s (J519 cycles at 4 or 8 ms), got {self.cycle_s}")
        if not 1e-5 <= self.physics_timestep_s <= self.cycle_s:
            raise ConfigValueError("physics_timestep_s", f"must be in [1e-5, cycle_s] s, got {self.physics_timestep_s}")
        ratio = self.cycle_s / self.physics_timestep_s
        if abs(ratio - round(ratio)) > 1e-9:
            raise ConfigValueError("physics_timestep_s", f"cycle_s ({self.cycle_s}) must be a whole multiple of it")
