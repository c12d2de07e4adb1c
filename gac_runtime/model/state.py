"""What a robot link reports each cycle, in no link's vocabulary: every link maps its own wire bits onto this.

``RobotState`` is the runtime's only view of a robot: joint state, the F/T wrench with where it came from and
how old it is, and a ``RobotStatus`` rich enough for a real controller (ready, moving, stopped and why,
e-stopped, teach pendant enabled, the controller's safety speed scale).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np


class StopCause(enum.Enum):
    """Why the robot itself stopped (NONE while it runs)."""

    NONE = "none"
    WATCHDOG = "watchdog"  # it saw no valid command for too long
    PROTECTIVE = "protective"  # contact force, collision detection, a safety function
    JOINT_LIMIT = "joint_limit"
    ERROR = "error"  # any other alarm
    E_STOP = "e_stop"


class WrenchSource(enum.Enum):
    """Where ``RobotState.wrench`` came from."""

    NONE = "none"  # the link has no F/T reading (zeros)
    ROBOT = "robot"  # carried in the robot's own status packet
    SENSOR = "sensor"  # a separate F/T sensor link


@dataclass(slots=True)
class RobotStatus:
    ready: bool = False  # streaming, commands accepted
    in_motion: bool = False
    stop: StopCause = StopCause.NONE
    e_stopped: bool = False
    teach_pendant_enabled: bool = False
    safety_scale: float = 1.0  # the controller's own speed override, (0, 1]
    code: int = 0  # the link's raw status bits (recorded as they came)
    detail: str = ""  # the link's name for the stop, e.g. its error code

    @property
    def stopped(self) -> bool:
        return self.stop is not StopCause.NONE or self.e_stopped


@dataclass(slots=True)
class RobotState:
    """One status of the robot, as received."""

    seq: int  # the robot's sequence number of this status
    time_s: float  # robot clock, s
    status: RobotStatus
    q: np.ndarray  # rad
    qdot: np.ndarray  # rad/s
    wrench: np.ndarray  # raw F/T reading in the sensor frame [N; N m]: load of the tool on the sensor
    received_ns: int  # local monotonic time of reception (time.perf_counter_ns)
    wrench_source: WrenchSource = WrenchSource.ROBOT
    wrench_age_s: float = 0.0  # how old the wrench was when this state was received
    sensor_fault: str | None = None  # the F/T link failed (status, silence): the runtime stops safely
    cmd_missed: int = 0  # the robot's count of cycles without a command answering their status (0: not reported)
    cmd_stale: int = 0  # the robot's count of commands that answered an older status
    command_taken: bool | None = None  # the controller took the command answering the previous status (None: not known)
