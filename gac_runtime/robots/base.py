"""The robot interface the runtime drives, in the manner of LeRobot's ``Robot``.

connect -> read_state / send_velocity ... -> stop -> disconnect, or use it as a context manager.
The runtime loop cannot tell which implementation it has: ``UdpRobot`` (the FANUC-style UDP protocol)
or ``SimRobot`` (the same emulated controller in-process, one cycle per command).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from gac_runtime.transport.protocol import ErrorCode, Status, StatusBits


class RobotError(RuntimeError):
    """The robot link failed: not connected, no answer, or the robot refused."""


@dataclass(slots=True)
class RobotState:
    """One status of the robot, as received."""

    seq: int  # the robot's sequence number of this status
    time_s: float  # robot clock, s
    bits: StatusBits
    error: ErrorCode
    q: np.ndarray  # rad
    qdot: np.ndarray  # rad/s
    wrench: np.ndarray  # raw F/T reading in the sensor frame [N; N m]: load of the tool on the sensor
    cmd_missed: int  # robot's count of cycles with no command answering their status
    cmd_stale: int  # robot's count of commands that answered an older status
    received_ns: int  # local monotonic time of reception (time.perf_counter_ns)


def state_from_status(s: Status, received_ns: int) -> RobotState:
    return RobotState(
        seq=s.seq,
        time_s=s.time_us * 1e-6,
        bits=s.bits,
        error=s.error,
        q=np.array(s.q),
        qdot=np.array(s.qdot),
        wrench=np.array(s.wrench),
        cmd_missed=s.cmd_missed,
        cmd_stale=s.cmd_stale,
        received_ns=received_ns,
    )


def limit_velocity(qdot, qdot_max: np.ndarray) -> tuple[np.ndarray, float]:
    """Uniformly scale a joint-velocity command into |qdot_i| <= qdot_max_i; non-finite becomes zero."""
    qdot = np.asarray(qdot, dtype=float)
    if qdot.shape != qdot_max.shape:
        raise ValueError(f"qdot: expected {qdot_max.shape[0]} values, got shape {qdot.shape}")
    if not np.all(np.isfinite(qdot)):
        return np.zeros_like(qdot_max), 0.0
    ratio = float(np.max(np.abs(qdot) / qdot_max))
    if ratio <= 1.0:
        return qdot, 1.0
    return qdot / ratio, 1.0 / ratio


class Robot(abc.ABC):
    """A joint-velocity-commanded arm that streams its state."""

    def __init__(self, qdot_max):
        self.qdot_max = np.asarray(qdot_max, dtype=float)

    @property
    @abc.abstractmethod
    def is_connected(self) -> bool: ...

    @abc.abstractmethod
    def connect(self, timeout_s: float = 2.0) -> RobotState:
        """Open the link and start streaming; returns the first state. Raises RobotError."""

    @abc.abstractmethod
    def read_state(self, timeout_s: float = 0.0, due_ns: int | None = None, spin_s: float = 0.0003) -> RobotState | None:
        """The newest state not returned before (older ones are dropped), or None if none came in time.

        With ``due_ns`` (perf_counter_ns when the next status is expected) a waiting read sleeps until
        ``spin_s`` before it is due, then spins, so the reply leaves as soon as the status is in.
        """

    @abc.abstractmethod
    def _send(self, seq: int, qdot: np.ndarray, last: bool) -> None: ...

    def send_velocity(self, seq: int, qdot, *, last: bool = False) -> np.ndarray:
        """Command joint velocities (rad/s) answering status ``seq``; returns what was sent after limits."""
        if not self.is_connected:
            raise RobotError("send_velocity: not connected")
        sent, _ = limit_velocity(qdot, self.qdot_max)
        self._send(seq, sent, last)
        return sent

    @abc.abstractmethod
    def stop(self) -> None:
        """End the stream: a zero last-command, then a stop packet. Safe to call twice."""

    @abc.abstractmethod
    def disconnect(self) -> None: ...

    def counters(self) -> dict[str, int]:
        """What the link counted (bad packets, drops, ...)."""
        return {}

    def __enter__(self):
        if not self.is_connected:
            self.connect()
        return self

    def __exit__(self, *exc):
        try:
            if self.is_connected:
                self.stop()
        finally:
            self.disconnect()
        return False
