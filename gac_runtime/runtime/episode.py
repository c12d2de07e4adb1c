"""One episode's state in the loop: what ``Runtime`` keeps from its start to its summary, in one place."""

from __future__ import annotations

import collections
import enum
from dataclasses import dataclass, field

import numpy as np

from gac_runtime.common.timing import TickStats
from gac_runtime.model.state import RobotState


class Phase(enum.Enum):
    """Where an episode is: a real arm's move to its start, the F/T bias, waiting for a gain source, control."""

    RESET = "reset"
    BIAS = "bias"
    WAIT_GAINS = "wait_gains"
    CONTROL = "control"


@dataclass
class Episode:
    """The per-episode state of ``Runtime``'s loop (new for each episode; nothing of it outlives the summary)."""

    stats: TickStats
    taken_window: int  # loop.taken_window: the controller's word on this many recent commands is kept
    bias_ticks: int = 0
    every: int = 1  # a progress line every this many ticks
    phase: Phase = Phase.BIAS
    ticks: int = 0  # ticks that counted (a fault's or a signal's last tick does not)
    control_ticks: int = 0
    stale: int = 0  # ticks in a row without a new status
    stale_total: int = 0
    robot_misses: int = 0
    taken: collections.deque = field(init=False)  # the controller's word on the recent commands (True: taken)
    not_taken: int = 0  # how many of ``taken`` are False (kept as they come and go: no sum over the window a tick)
    t_success: float | None = None
    wait_since: float | None = None  # WAIT_GAINS: since when (monotonic)
    operator_started: bool = False  # a paced episode: the operator has started it
    last_state: RobotState | None = None
    q_hold: np.ndarray | None = None  # a torque arm's hold: the joints where it began
    bias_start: int = 0
    reset_stage: str = "retract"  # RESET: retract along the tool axis, then move
    reset_ticks: int = 0
    q_start: np.ndarray | None = None  # RESET: the joint configuration to move to
    p_retract0: np.ndarray | None = None
    arrived_ns: int = 0  # the current status's arrival (the robot's cadence), where the link can tell
    t_sent: int = 0  # when the tick's command left (perf_counter_ns; 0: none yet this tick)
    c_sent: int = 0  # the thread CPU time then

    def __post_init__(self):
        self.taken = collections.deque(maxlen=self.taken_window)

    def note_taken(self, taken: bool) -> int:
        """The controller's word on one more command: how many in the window it did not take."""
        if len(self.taken) == self.taken.maxlen:
            self.not_taken -= not self.taken[0]  # the oldest leaves the window
        self.taken.append(taken)
        self.not_taken += not taken
        return self.not_taken
