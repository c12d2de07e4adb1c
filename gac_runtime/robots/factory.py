"""The link a config asks for, importing only that link's module (LeRobot's ``make_robot_from_config``)."""

from __future__ import annotations

import numpy as np

from gac_runtime.control.schema import RobotConfig
from gac_runtime.control.task import Task
from gac_runtime.model.registry import get_robot
from gac_runtime.robots.base import Robot


def make_robot(robot: RobotConfig, link, joint_speed_scale: float, task: Task | None) -> Robot:
    """``link``: a ``LinkConfig`` (kind + one config per link kind); joint speeds scaled by ``joint_speed_scale``."""
    desc = get_robot(robot.model)
    qdot_max = np.array(desc.qdot_max) * joint_speed_scale
    if link.kind == "udp":
        from gac_runtime.robots.udp import UdpRobot

        return UdpRobot(qdot_max, link.udp)
    if link.kind == "sim":
        from gac_runtime.robots.sim.robot import SimRobot

        flange_T_tool = None if robot.tool is None else robot.tool.matrix()
        r = SimRobot(desc, link.sim, task, flange_T_tool)
        r.qdot_max = qdot_max
        return r
    raise ValueError(f"link.kind: {link.kind!r}")  # the config's Literal refuses it first: a bug if reached
