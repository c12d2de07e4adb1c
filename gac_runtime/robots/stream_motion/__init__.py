"""FANUC Stream Motion (J519): codec in ``transport/stream_motion.py``, session over an injected transport in
``session.py``, the ``Robot`` in ``robot.py`` (velocities from the law become the position stream J519 takes)."""

from gac_runtime.robots.stream_motion.config import StreamMotionConfig

__all__ = ["StreamMotionConfig", "StreamMotionRobot"]


def __getattr__(name):
    if name == "StreamMotionRobot":
        from gac_runtime.robots.stream_motion.robot import StreamMotionRobot

        return StreamMotionRobot
    raise AttributeError(name)
