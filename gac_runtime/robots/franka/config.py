from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from gac_runtime.common.config import ConfigValueError


@dataclass(frozen=True)
class FrankaConfig:
    """The link to an FR3's FCI (libfranka connects to TCP 1337 on robot_host: one robot, or one emulator, an address)."""

    robot_host: str = "127.0.0.1"
    connect_timeout_s: float = 5.0  # the first state after Connect
    # "auto": libfranka's kEnforce on a PREEMPT_RT kernel (/sys/kernel/realtime = 1), else kIgnore, said in one log line
    realtime: Literal["auto", "enforce", "ignore"] = "auto"
    recover: bool = False  # a robot in reflex at connect: AutomaticErrorRecovery once (false: refuse in one line)
    # SetCollisionBehavior, the upper thresholds (lower ones: the same): beyond them the robot's own collision reflex
    collision_torque_nm: tuple[float, ...] = (40.0, 40.0, 36.0, 36.0, 32.0, 28.0, 24.0)
    collision_force: tuple[float, ...] = (60.0, 60.0, 60.0, 20.0, 20.0, 20.0)  # N x3, N m x3
    # the joint-velocity generator's joint impedance (SetJointImpedance), N m/rad
    joint_impedance: tuple[float, ...] = (3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0)
    load_kg: float = 0.0  # SetLoad: a payload beyond the end effector Desk knows (the sensor and peg go there)
    load_com_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # its centre of mass in the flange frame
    dry_run: bool = False  # connect and read the robot's states, run the law, start no motion: nothing is sent

    def __post_init__(self):
        if not self.connect_timeout_s > 0:
            raise ConfigValueError("connect_timeout_s", "must be > 0")
        for name, n in (("collision_torque_nm", 7), ("collision_force", 6), ("joint_impedance", 7)):
            v = getattr(self, name)
            if len(v) != n or any(not x > 0 for x in v):
                raise ConfigValueError(name, f"expected {n} values > 0, got {list(v)}")
        if self.load_kg < 0:
            raise ConfigValueError("load_kg", f"must be >= 0, got {self.load_kg}")
