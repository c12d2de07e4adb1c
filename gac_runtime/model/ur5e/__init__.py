"""Universal Robots UR5e: Menagerie's kinematics and inertias (see the MJCF header and NOTICE), UR's published limits."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gac_runtime.model.description import PEG_TOOL, RobotDescription, TorqueDrive

_TWO_PI = 2.0 * np.pi
# UR5e technical specifications: every joint +-360 deg at 180 deg/s (the elbow +-180 deg: it meets the arm beyond)
_Q_MAX = (_TWO_PI, _TWO_PI, np.pi, _TWO_PI, _TWO_PI, _TWO_PI)  # rad
_DQ_MAX = (np.pi,) * 6  # rad/s
# UR publishes no joint acceleration or jerk limit (ur_rtde refuses speedj accelerations above 40 rad/s^2): estimates
# as the LR Mate's, full speed in 0.25 s and full acceleration in 0.05 s; the emulated controller serves the same
_DDQ_MAX = (np.pi / 0.25,) * 6  # rad/s^2
_DDDQ_MAX = (np.pi / 0.25 / 0.05,) * 6  # rad/s^3
# the drives' torques as Menagerie's actuators (size 3: shoulder and elbow, size 1: wrists); their rate assumed
_TAU_MAX = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)  # N m
_DTAU_MAX = (1500.0, 1500.0, 1500.0, 500.0, 500.0, 500.0)  # N m/s

UR5E = RobotDescription(
    name="ur5e",
    model_path=Path(__file__).with_name("ur5e.xml"),
    joint_names=("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
                 "wrist_3_joint"),
    q_min=tuple(-v for v in _Q_MAX),
    q_max=_Q_MAX,
    qdot_max=_DQ_MAX,
    qddot_max=_DDQ_MAX,
    qdddot_max=_DDDQ_MAX,
    flange_site="flange",
    tool_site="tool",
    ft_site="ft",
    **PEG_TOOL,  # the sensor and peg on the flange, as on the other arms
    # tool tip at (0.45, 0, 0.30) m, peg pointing straight down (tool x along world -x), elbow up, wrist 2 at -90 deg
    q_home=(2.840857734073693, -1.6949617451465349, 1.9150621397945078, -1.7908967214428697, -1.5707963267948968,
            1.2700614072787964),
    # the controller compensates gravity; armature as Menagerie's joints (no damping there: the drives' own, assumed)
    torque=TorqueDrive(armature=(0.1,) * 6, damping=(0.5,) * 6, tau_max=_TAU_MAX, tau_rate_max=_DTAU_MAX,
                       gravity_compensated=True),
    own_link="ur",
)

__all__ = ["UR5E"]
