"""A link that replays recorded robot states (benchmarks, regression tests, debugging a recorded run)."""

from gac_runtime.robots.replay.robot import ReplayRobot

__all__ = ["ReplayRobot"]
