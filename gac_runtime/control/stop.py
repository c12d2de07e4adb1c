"""Why an episode ended, with its classification: a task outcome, an operator's signal, or a fault."""

from __future__ import annotations

import enum

from gac_runtime.model.state import StopCause


class StopReason(enum.StrEnum):
    """The summary's ``stop_reason`` (its value is the string the JSON carries)."""

    SUCCESS = "success"
    TIME_LIMIT = "time_limit"
    STUCK = "stuck"
    SIGNAL = "signal"
    NO_ROBOT = "no_robot"
    NO_GAIN_SOURCE = "no_gain_source"
    STALE_STATE = "stale_state"
    LINK_DEGRADED = "link_degraded"  # too many of the last commands were not taken by the controller (late or lost)
    ROBOT_WATCHDOG_STOP = "robot_watchdog_stop"
    ROBOT_PROTECTIVE_STOP = "robot_protective_stop"
    ROBOT_ERROR = "robot_error"
    FORCE_LIMIT = "force_limit"
    WORKSPACE = "workspace"
    SPEED_LIMIT = "speed_limit"  # a torque law's tool point moved faster than safety.max_tool_speed_torque_m_s
    FT_FAULT = "ft_fault"  # the F/T sensor link reported a fault or went silent
    RESET_FAILED = "reset_failed"  # the move to the episode's start pose did not end in time
    PREFLIGHT = "preflight"  # the controller refused, or was not fit, to start (e-stop, teach pendant, version, ...)
    INTERNAL_ERROR = "internal_error"  # an exception in the runtime's own tick (a bug): the arm stopped, the traceback logged

    @property
    def is_fault(self) -> bool:
        """A fault of the system (exit 3), not an outcome of the task or an operator's stop."""
        return self not in _NOT_FAULTS

    @property
    def is_task_outcome(self) -> bool:
        """Decided by the task monitor at the end of a computed tick (that tick counts)."""
        return self in _TASK_OUTCOMES


_TASK_OUTCOMES = frozenset({StopReason.SUCCESS, StopReason.TIME_LIMIT, StopReason.STUCK})
_NOT_FAULTS = _TASK_OUTCOMES | {StopReason.SIGNAL}

FAULT_REASONS = tuple(r.value for r in StopReason if r.is_fault)


def robot_stop_reason(cause: StopCause, detail: str) -> tuple[StopReason, str]:
    """The episode's stop reason and message when the robot itself stopped."""
    if cause is StopCause.PROTECTIVE:
        return StopReason.ROBOT_PROTECTIVE_STOP, f"robot protective stop ({detail})"
    if cause is StopCause.WATCHDOG:
        return StopReason.ROBOT_WATCHDOG_STOP, "robot watchdog stop: it saw no valid command for too long" + (
            f" ({detail})" if detail and detail != "WATCHDOG" else "")  # a robot that names it (an FR3's reflex)
    if cause is StopCause.E_STOP:
        return StopReason.ROBOT_ERROR, "robot emergency stop"
    return StopReason.ROBOT_ERROR, f"robot stopped with error {detail}"
