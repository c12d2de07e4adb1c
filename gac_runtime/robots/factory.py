"""The link a config asks for, importing only that link's module (LeRobot's ``make_robot_from_config``)."""

from __future__ import annotations

from gac_runtime.control.schema import RobotConfig
from gac_runtime.control.task import Task
from gac_runtime.robots.base import Robot
from gac_runtime.robots.registry import LinkContext, get_link


def make_robot(robot: RobotConfig, link, joint_speed_scale: float, task: Task | None, period_s: float,
               actuation: str = "velocity") -> Robot:
    """``link``: a ``LinkConfig`` (kind + one section per link kind, robots/registry.py). The command stream is limited
    to ``joint_speed_scale`` of the arm's joint velocity, acceleration and jerk limits, at the control period;
    ``actuation`` is what the run's law commands (a link that offers both starts that stream)."""
    kind = get_link(link.kind)
    r = kind.build(LinkContext(getattr(link, kind.section), robot, joint_speed_scale, period_s, task, link.ft.source,
                               actuation))
    if link.ft.source == "rdt":
        from gac_runtime.robots.netft.sensor import NetFtSensor

        r.ft_sensor = NetFtSensor(link.ft)
    return r
