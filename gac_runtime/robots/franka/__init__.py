"""A Franka FR3 over FCI through Franka's own binding of libfranka (pylibfranka, the 'franka' extra): the settings in
``config.py``, the ``Robot`` in ``robot.py`` (torque mode for GIC/CIC, the joint-velocity generator for GAC/CAC)."""

from gac_runtime.robots.franka.config import FrankaConfig

__all__ = ["FrankaConfig", "FrankaRobot"]


def __getattr__(name):
    if name == "FrankaRobot":
        from gac_runtime.robots.franka.robot import FrankaRobot

        return FrankaRobot
    raise AttributeError(name)
