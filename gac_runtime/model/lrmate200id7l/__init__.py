"""FANUC LR Mate 200iD/7L: published kinematics and limits, approximated inertia (see the MJCF header)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gac_runtime.model.description import PEG_TOOL, RobotDescription, TorqueDrive

_DEG = np.pi / 180.0


LRMATE200ID7L = RobotDescription(
    name="lrmate200id7l",
    model_path=Path(__file__).with_name("lrmate200id7l.xml"),
    joint_names=tuple(f"joint_{i}" for i in range(1, 7)),
    # data sheet (deg): J1 +-170, J2 -100..145, J3 -70..213, J4 +-190, J5 +-125, J6 +-360
    q_min=tuple(float(v) for v in np.array([-170, -100, -70, -190, -125, -360]) * _DEG),
    q_max=tuple(float(v) for v in np.array([170, 145, 213, 190, 125, 360]) * _DEG),
    # data sheet (deg/s): 370, 310, 410, 550, 545, 1000
    qdot_max=tuple(float(v) for v in np.array([370, 310, 410, 550, 545, 1000]) * _DEG),
    # FANUC publishes no acceleration or jerk limits (a J519 controller serves its own tables): estimates, full
    # speed in 0.25 s and full acceleration in 0.05 s (6 cycles of 8 ms); the emulator serves the same numbers
    qddot_max=tuple(float(v) for v in np.array([370, 310, 410, 550, 545, 1000]) * _DEG / 0.25),
    qdddot_max=tuple(float(v) for v in np.array([370, 310, 410, 550, 545, 1000]) * _DEG / 0.25 / 0.05),
    flange_site="flange",
    tool_site="tool",
    ft_site="ft",
    **PEG_TOOL,  # peg tip: sensor 25 mm + holder 30 mm + peg 44 mm along the flange z axis
    # tool tip at (0.45, 0, 0.30) m, peg pointing straight down (tool z = -world z)
    q_home=tuple(float(v) for v in np.array([0.0, 11.412, -35.405, 0.0, -43.183, 0.0]) * _DEG),
    # torque-driven (the paper's simulated arm): armature and joint damping of the paper code's LR Mate model
    # (GIC_Learning_public, chain_peg_fanuc.xml); torque and torque-rate limits assumed (a 7 kg-payload arm's), not
    # FANUC's. With the MJCF's lighter armature GIC's wrist torques wanted to change faster than the rate limit on
    # most ticks (docs/results.md, "What had to change in the set-up"). Nothing compensates gravity: the law adds G(q).
    torque=TorqueDrive(armature=(5.0, 2.5, 1.667, 1.25, 1.0, 0.833), damping=(1.0,) * 6,
                       tau_max=(300.0, 300.0, 150.0, 40.0, 40.0, 25.0),
                       tau_rate_max=(3000.0, 3000.0, 3000.0, 1000.0, 1000.0, 1000.0)),
)

__all__ = ["LRMATE200ID7L"]
