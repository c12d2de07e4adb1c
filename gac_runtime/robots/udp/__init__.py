"""``UdpRobot``: the client side of the FANUC-style UDP protocol (docs/protocol.md)."""

from gac_runtime.robots.udp.config import UdpRobotConfig
from gac_runtime.robots.udp.robot import UdpRobot

__all__ = ["UdpRobot", "UdpRobotConfig"]
