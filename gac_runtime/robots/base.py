"""The robot interface the runtime drives, in the manner of LeRobot's ``Robot``.

connect -> read_state / send_velocity ... -> stop -> disconnect, or use it as a context manager.
The runtime loop cannot tell which implementation it has: every link reports a protocol-neutral
``RobotState`` (gac_runtime.model.state) and says what it knows of the episode through ``episode_info``.
"""

from __future__ import annotations

import abc
import time

import numpy as np

from gac_runtime.common.errors import RobotError
from gac_runtime.core.limits import JointLimiter, JointLimits, TorqueLimiter, scale_to_limits
from gac_runtime.model.state import RobotState, RobotStatus, StopCause, WrenchSource
from gac_runtime.robots.rehearsal import RehearsalSchedule

__all__ = ["Robot", "RobotError", "RobotState", "RobotStatus", "StopCause", "WrenchSource"]


class Robot(abc.ABC):
    """A joint-velocity-commanded (or, where ``actuations`` says so, joint-torque-commanded) arm that streams its state.

    Every command passes the same ``JointLimiter`` (velocity, acceleration and jerk of every axis, from the
    first command at rest to the last): no link can command a step in velocity. ``stop`` decelerates to rest
    within those limits before the last command. A robot built with ``qdot_max`` alone (a test double) only
    scales into the velocity limits. A torque-driven link (``actuations`` holds "torque") takes ``send_torque``, every
    command through a ``TorqueLimiter`` (torque and torque rate); its ``stop`` hands the arm to the robot's brake.
    """

    actuations: tuple[str, ...] = ("velocity",)  # what the link takes: joint velocities, joint torques
    one_command_per_status = False  # True: a status answered once is never answered again (J519: it would replace it)
    clocked = True  # its statuses come on a clock of its own (False: each command advances it, as the in-process sim)

    def __init__(self, qdot_max=None, limits: JointLimits | None = None, dt: float | None = None):
        if limits is not None:
            if dt is None:
                raise ValueError("dt: a limited robot needs its command period")
            self.limiter: JointLimiter | None = JointLimiter(limits, dt)
            self.qdot_max = np.asarray(limits.velocity, dtype=float)
        else:
            self.limiter = None
            self.qdot_max = np.asarray(qdot_max, dtype=float)
        self.dt = dt
        self._zero = np.zeros(self.qdot_max.shape)
        self._last_read: RobotState | None = None  # the newest state read, and the seq last answered
        self._answered_seq: int | None = None
        self._last_sent = self._zero
        self.commands_skipped_answered = 0  # commands not sent: their status was answered already
        self.rehearsal: RehearsalSchedule | None = None  # the loop's, when it rehearses (loop.rehearse_s): a waiting
        # read asks it when to break for the tick's code before the status is due
        self.rehearsals_cut = 0  # how many a status cut short (status_waiting)
        self.ft_sensor = None  # an F/T sensor link (e.g. robots.netft.NetFtSensor) whose readings states carry
        self.safety_scale = 1.0  # the controller's own speed override, from its last status
        self.torque_limiter: TorqueLimiter | None = None  # a torque-driven link's
        # the contact force at which the robot's own collision reflex stops it (a Franka's Cartesian thresholds), N;
        # the runtime keeps its force stop below it (None: no such reflex, or none this link sets)
        self.collision_force_n: float | None = None
        self.mode = "velocity"  # what this stream commands (``use_torque`` switches a link that offers both)

    def use_torque(self) -> None:
        """Command joint torques on this link (RobotError if it does not take them)."""
        if "torque" not in self.actuations or self.torque_limiter is None:
            raise RobotError(f"this link takes {' and '.join(self.actuations)} commands, not joint torques")
        self.mode = "torque"

    @property
    @abc.abstractmethod
    def is_connected(self) -> bool: ...

    @abc.abstractmethod
    def connect(self, timeout_s: float = 2.0) -> RobotState:
        """Open the link and start streaming; returns the first state. Raises RobotError.

        Every link keeps the same contract: a start the robot refuses because another client holds its session (a BUSY
        reply, or silence) is retried until ``timeout_s``, then ends in one line naming the robot; each state says, where
        the protocol tells, whether the command answering the status before was taken (``command_taken``: the loop
        stops a link that loses too many)."""

    def read_state(self, timeout_s: float = 0.0, due_ns: int | None = None, spin_s: float = 0.0003) -> RobotState | None:
        """The newest state not returned before (older ones are dropped), or None if none came in time.

        With ``due_ns`` (perf_counter_ns when the next status is expected) a waiting read sleeps until
        ``spin_s`` before it is due, then spins, so the reply leaves as soon as the status is in. With an F/T
        sensor link attached, the state carries its newest reading (``wrench_source`` SENSOR, its age).
        """
        return self._deliver(self._read_state(timeout_s, due_ns, spin_s))

    def _deliver(self, state: RobotState | None) -> RobotState | None:
        """A state on its way out: the controller's speed override noted, the F/T sensor's reading put in."""
        if state is not None:
            self._last_read = state
            self.safety_scale = state.status.safety_scale if 0.0 < state.status.safety_scale <= 1.0 else 1.0
            if self.ft_sensor is not None:
                if self.ft_sensor.sock is None:
                    self.ft_sensor.start()  # RobotError when the box does not stream: before any motion
                self.ft_sensor.fill(state, self.dt or 0.008)
        return state

    def open_devices(self) -> None:
        """Start the devices the link holds besides the robot (an attached F/T sensor); RobotError if one is silent."""
        if self.ft_sensor is not None and self.ft_sensor.sock is None:
            self.ft_sensor.start()

    def release(self) -> None:
        """Let go of devices the link holds besides the robot (an attached F/T sensor stops streaming)."""
        if self.ft_sensor is not None:
            self.ft_sensor.stop()

    @abc.abstractmethod
    def _read_state(self, timeout_s: float, due_ns: int | None, spin_s: float) -> RobotState | None:
        """The link's newest status as a ``RobotState``."""

    @abc.abstractmethod
    def _send(self, seq: int, qdot: np.ndarray, last: bool) -> None: ...

    def send_velocity(self, seq: int, qdot, *, last: bool = False) -> np.ndarray:
        """Command joint velocities (rad/s) answering status ``seq``; returns what was sent after limits."""
        if not self._may_answer("send_velocity", seq):
            return self._last_sent
        if self.safety_scale < 1.0:
            qdot = np.asarray(qdot, dtype=float) * self.safety_scale  # the controller's override, honoured uniformly
        if self.limiter is not None:
            sent = self.limiter(qdot)
        else:
            sent, _ = scale_to_limits(qdot, self.qdot_max)
        self._send(seq, sent, last)
        self._answered_seq, self._last_sent = seq, sent
        return sent

    @property
    def rehearsals(self) -> int:
        """How many rehearsals ran in this link's waits."""
        return 0 if self.rehearsal is None else self.rehearsal.count

    def _rehearsal_at(self, due_ns: int | None) -> int | None:
        """When a waiting read breaks for a rehearsal (the schedule's clock, ns), or None (robots/rehearsal.py)."""
        return None if self.rehearsal is None else self.rehearsal.first_at(due_ns)

    def _run_rehearsal(self, now: int) -> int | None:
        """One rehearsal (the tick's code once more, warm when the status comes); when the next is due, or None."""
        return None if self.rehearsal is None else self.rehearsal.rehearse(now)

    def _rehearsing(self) -> bool:
        """A rehearsal schedule is set and on."""
        return self.rehearsal is not None and self.rehearsal.active

    def rehearse_send(self) -> None:
        """The send path's code on the last command (the joint limiter's own ``__call__`` on a copy of it, the packing
        into a scratch buffer): nothing changes, nothing is sent. Part of the loop's rehearsal (loop.rehearse_s)."""
        sent = self._last_sent if self.limiter is None else self.limiter.rehearse(self._last_sent)
        self._rehearse_wire(sent)

    def _rehearse_wire(self, qdot: np.ndarray) -> None:
        """A link's wire code, nothing sent or counted: ``qdot`` packed into a scratch buffer, the newest status decoded
        again (links with a wire format override this)."""

    def _may_answer(self, what: str, seq: int) -> bool:
        """Connected (else RobotError), and status ``seq`` not answered already where a second answer would replace the
        first (``one_command_per_status``: then it is counted and skipped)."""
        if not self.is_connected:
            raise RobotError(f"{what}: not connected")
        if self.one_command_per_status and seq == self._answered_seq:
            self.commands_skipped_answered += 1  # the status has its command: a second one would replace it
            return False
        return True

    def _send_torque(self, seq: int, tau: np.ndarray, last: bool) -> None:
        raise RobotError("this link takes no joint torques")

    def send_torque(self, seq: int, tau, *, last: bool = False) -> np.ndarray:
        """Command joint torques (N m, gravity included) answering status ``seq``; returns what was sent after the
        torque and torque-rate limits."""
        if not self._may_answer("send_torque", seq):
            return self._last_sent
        if self.mode != "torque":
            raise RobotError("send_torque: this stream commands velocities (use_torque() first)")
        sent = self.torque_limiter(tau)
        self._send_torque(seq, sent, last)
        self._answered_seq, self._last_sent = seq, sent
        return sent

    @property
    def limited(self) -> bool:
        """The last command was changed by the acceleration or jerk limits (the law's state must follow it)."""
        limiter = self.torque_limiter if self.mode == "torque" else self.limiter
        return limiter is not None and limiter.limited

    def _start_stream(self) -> None:
        """A new stream starts at rest (links call this when they connect)."""
        if self.limiter is not None:
            self.limiter.reset()
        if self.torque_limiter is not None:
            self.torque_limiter.reset()
        self._last_read, self._answered_seq, self._last_sent = None, None, self._zero

    def stop(self, timeout_s: float = 2.0) -> None:
        """End the stream: decelerate to rest within the limits, one command per status, then ``_finish``.

        Stops decelerating early when the link goes silent or the robot stopped itself. Safe to call twice.
        """
        if not self.is_connected:
            return
        if self.mode == "velocity" and self.limiter is not None and not self.limiter.at_rest:
            end = time.monotonic() + timeout_s
            wait = 3.0 * (self.dt or 0.008)
            pending = self._last_read if self._last_read is not None and self._last_read.seq != self._answered_seq else None
            while not self.limiter.at_rest and time.monotonic() < end:
                state, pending = (pending, None) if pending is not None else (self.read_state(wait), None)
                if state is None or state.status.stopped:
                    break
                self.send_velocity(state.seq, self._zero)
        self._finish()

    @abc.abstractmethod
    def _finish(self) -> None:
        """The link's end of a stream: a zero last command, then its stop packet. Safe to call twice."""

    @abc.abstractmethod
    def disconnect(self) -> None: ...

    def status_waiting(self) -> bool:
        """A datagram is waiting to be read (a status, most likely): a rehearsal asks before its call and its send
        path, and stops. Links that cannot tell say False."""
        return False

    def status_arrival_ns(self) -> int:
        """When the newest status reached this host (its socket's kernel timestamp, perf_counter_ns), 0 where the link
        cannot tell: asked after its command has left, so the loop can time status arrival -> command sent."""
        return 0

    def counters(self) -> dict[str, int]:
        """What the link counted (bad packets, drops, ...)."""
        out = self.ft_sensor.counters() if self.ft_sensor is not None else {}
        if self.rehearsals:
            out = {**out, "rehearsals": self.rehearsals, "rehearsals_cut": self.rehearsals_cut}
        return out

    def episode_info(self) -> dict:
        """What the robot knows of the current episode (e.g. the emulator's start seed); recorded as metadata."""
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
