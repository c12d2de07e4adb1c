"""Franka Research 3: Menagerie's kinematics and inertias (see the MJCF header and NOTICE), Franka's published limits."""

from __future__ import annotations

from pathlib import Path

from gac_runtime.model.description import PEG_TOOL, RobotDescription, TorqueDrive


def _turned_half_about_z(z: float) -> tuple[tuple[float, ...], ...]:
    return ((-1.0, 0.0, 0.0, 0.0), (0.0, -1.0, 0.0, 0.0), (0.0, 0.0, 1.0, z), (0.0, 0.0, 0.0, 1.0))


# Franka's "Limits for Franka Research 3" (frankarobotics.github.io/docs/control_parameters.html), joint space
_Q_MIN = (-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159)  # rad
_Q_MAX = (2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159)  # rad
_DQ_MAX = (2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26)  # rad/s
_DDQ_MAX = (10.0,) * 7  # rad/s^2
_DDDQ_MAX = (5000.0,) * 7  # rad/s^3
_TAU_MAX = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)  # N m
_DTAU_MAX = (1000.0,) * 7  # N m/s

FR3 = RobotDescription(
    name="fr3",
    model_path=Path(__file__).with_name("fr3.xml"),
    joint_names=tuple(f"fr3_joint{i}" for i in range(1, 8)),
    q_min=_Q_MIN,
    q_max=_Q_MAX,
    qdot_max=_DQ_MAX,
    qddot_max=_DDQ_MAX,
    qdddot_max=_DDDQ_MAX,
    flange_site="flange",
    tool_site="tool",
    ft_site="ft",
    # peg tip: sensor 25 mm + holder 30 mm + peg 44 mm along the flange z axis, as on the LR Mate; its x axis is the
    # flange's -x (the square peg is the same turned half a turn), so that the tasks' goals, whose tool x is world -x,
    # are reached with joint 7 near 0 (its range is +-172.8 deg)
    **{**PEG_TOOL, "flange_T_tool": _turned_half_about_z(0.099)},
    # tool tip at (0.45, 0, 0.30) m, peg pointing straight down (tool x along world -x), joints 1, 3, 5, 7 at 0
    q_home=(0.0, -0.2538008673830988, 0.0, -2.4380010221933217, 0.0, 2.1842001548102234, 0.0),
    # FCI's external controller: tau_J_d is "without gravity" (the robot compensates it); the joints as Menagerie's
    torque=TorqueDrive(armature=(0.195,) * 4 + (0.074,) * 3, damping=(0.21,) * 7, tau_max=_TAU_MAX,
                       tau_rate_max=_DTAU_MAX, gravity_compensated=True),
    own_link="franka",
)

__all__ = ["FR3"]
