"""In-process emulated robot: the emulator's controller without UDP, one cycle per command.

``SimRobot`` is imported lazily: its config (``SimRobotConfig``) must not pull MuJoCo into a runtime that
drives a real robot.
"""

from gac_runtime.robots.sim.config import SimRobotConfig

__all__ = ["SimRobot", "SimRobotConfig"]


def __getattr__(name):
    if name == "SimRobot":
        from gac_runtime.robots.sim.robot import SimRobot

        return SimRobot
    raise AttributeError(name)
