"""``GacRobot``: the gac link, the client side of the project's FANUC-style UDP protocol (docs/protocol.md)."""

from gac_runtime.robots.gac.config import GacRobotConfig
from gac_runtime.robots.gac.robot import GacRobot

__all__ = ["GacRobot", "GacRobotConfig"]
