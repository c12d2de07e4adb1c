"""What the runtime needs to know about an arm: its model file, joints, limits and tool-side frames."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gac_runtime.core.limits import JointLimits


def translation_z(z: float) -> tuple[tuple[float, ...], ...]:
    """A pose z m along the z axis (a tool or sensor frame on the flange's axis)."""
    return ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, z), (0.0, 0.0, 0.0, 1.0))


# the project's tool on every arm: an F/T sensor 25 mm thick on the flange, then holder 30 mm and peg 44 mm (0.5 kg
# with their centre of mass 30 mm beyond the sensor); the tool frame at the peg tip, z along the peg
PEG_TOOL = {"flange_T_tool": translation_z(0.099), "flange_T_ft": translation_z(0.025), "tool_mass": 0.5,
            "tool_com_ft": (0.0, 0.0, 0.030)}


@dataclass(frozen=True)
class TorqueDrive:
    """The arm's joints when torque-driven: rotor armature and joint damping of the model, the drive's torque and
    torque-rate limits, and whether the controller compensates gravity itself (then a commanded torque excludes it)."""

    armature: tuple[float, ...]  # kg m^2
    damping: tuple[float, ...]  # N m s/rad
    tau_max: tuple[float, ...]  # N m
    tau_rate_max: tuple[float, ...]  # N m/s
    gravity_compensated: bool = False


@dataclass(frozen=True)
class RobotDescription:
    """Static facts of one arm model (SI units; angles in rad)."""

    name: str
    model_path: Path  # MJCF loaded by both MuJoCo and pinocchio
    joint_names: tuple[str, ...]
    q_min: tuple[float, ...]  # rad
    q_max: tuple[float, ...]  # rad
    qdot_max: tuple[float, ...]  # rad/s, the manufacturer's joint speed limits
    qddot_max: tuple[float, ...]  # rad/s^2, joint acceleration limits (an estimate where the manufacturer gives none)
    qdddot_max: tuple[float, ...]  # rad/s^3, joint jerk limits (likewise)
    flange_site: str  # site whose frame is the flange (z out of the flange)
    tool_site: str  # site the loader re-places at the configured tool frame
    ft_site: str  # site of the F/T sensor's measuring frame
    flange_T_tool: tuple[tuple[float, ...], ...]  # default tool frame (peg tip) in the flange frame
    flange_T_ft: tuple[tuple[float, ...], ...]  # F/T measuring frame in the flange frame
    tool_mass: float  # kg, mass hanging on the sensor's measuring side
    tool_com_ft: tuple[float, float, float]  # its centre of mass in the F/T frame, m
    q_home: tuple[float, ...]  # a comfortable configuration above the work area
    torque: TorqueDrive  # the joints when torque-driven
    own_link: str | None = None  # the link its maker's controller speaks (robots/registry.py): gac demo's default for it

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def __post_init__(self):
        n = len(self.joint_names)
        per_joint = {"q_min": self.q_min, "q_max": self.q_max, "qdot_max": self.qdot_max, "qddot_max": self.qddot_max,
                     "qdddot_max": self.qdddot_max, "q_home": self.q_home, "torque.armature": self.torque.armature,
                     "torque.damping": self.torque.damping, "torque.tau_max": self.torque.tau_max,
                     "torque.tau_rate_max": self.torque.tau_rate_max}
        for key, v in per_joint.items():
            if len(v) != n:
                raise ValueError(f"{self.name}: {key} has {len(v)} values for {n} joints")

    def limits(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.array(self.q_min), np.array(self.q_max), np.array(self.qdot_max)

    def joint_limits(self, scale: float = 1.0) -> JointLimits:
        """Velocity, acceleration and jerk limits of every axis, all scaled by ``scale``."""
        return JointLimits(self.qdot_max, self.qddot_max, self.qdddot_max).scaled(scale, scale, scale)
