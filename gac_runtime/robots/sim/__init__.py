"""In-process emulated robot: the emulator's controller without UDP, one cycle per command."""

from gac_runtime.robots.sim.config import SimRobotConfig
from gac_runtime.robots.sim.robot import SimRobot

__all__ = ["SimRobot", "SimRobotConfig"]
