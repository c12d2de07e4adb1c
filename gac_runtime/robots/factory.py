"""The link a config asks for, importing only that link's module (LeRobot's ``make_robot_from_config``)."""

from __future__ import annotations

from gac_runtime.control.schema import RobotConfig
from gac_runtime.control.task import Task
from gac_runtime.model.registry import get_robot
from gac_runtime.robots.base import Robot


def make_robot(robot: RobotConfig, link, joint_speed_scale: float, task: Task | None, period_s: float) -> Robot:
    """``link``: a ``LinkConfig`` (kind + one config per link kind). The command stream is limited to
    ``joint_speed_scale`` of the arm's joint velocity, acceleration and jerk limits, at the control period."""
    desc = get_robot(robot.model)
    limits = desc.joint_limits(joint_speed_scale)
    ft = link.ft
    if link.kind in ("gac", "udp"):
        from gac_runtime.robots.udp import UdpRobot

        r: Robot = UdpRobot(cfg=link.udp, limits=limits, dt=period_s)
    elif link.kind == "stream-motion":
        from gac_runtime.robots.stream_motion.robot import StreamMotionRobot

        r = StreamMotionRobot(link.stream_motion, desc, joint_speed_scale, period_s, wrench_from_status=ft.source == "status")
    elif link.kind == "sim":
        from gac_runtime.robots.sim.robot import SimRobot

        flange_T_tool = None if robot.tool is None else robot.tool.matrix()
        r = SimRobot(desc, link.sim, task, flange_T_tool, limits=limits, dt=period_s)
    else:
        raise ValueError(f"link.kind: {link.kind!r}")  # the config's Literal refuses it first: a bug if reached
    if ft.source == "rdt":
        from gac_runtime.robots.netft.sensor import NetFtSensor

        r.ft_sensor = NetFtSensor(ft)
    return r
