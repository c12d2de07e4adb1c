"""``StreamMotionRobot``: a FANUC controller over Stream Motion (J519), behind the same ``Robot`` interface.

The law commands joint velocities; J519 takes positions. Each command passes the shared ``JointLimiter`` (its
limits from the controller's own threshold tables) and is integrated, q_cmd(k+1) = q_cmd(k) + q̇·Δt, from the
measured position at the start: the commanded position never jumps. Joint angles are degrees on the wire and
radians here. The pre-flight refuses, before any motion, a controller in error, e-stopped, with the teach
pendant enabled, speaking no version this codec knows, or cycling at another period than the law's.
"""

from __future__ import annotations

import time

import numpy as np

from gac_runtime.common.errors import PreflightError, RobotError
from gac_runtime.common.log import get_logger
from gac_runtime.core.limits import JointLimiter, JointLimits, StreamCheck
from gac_runtime.model.description import RobotDescription
from gac_runtime.model.state import RobotState, RobotStatus, StopCause, WrenchSource
from gac_runtime.robots.base import Robot
from gac_runtime.robots.stream_motion.config import StreamMotionConfig
from gac_runtime.robots.stream_motion.session import StreamMotionSession, Transport, UdpTransport
from gac_runtime.transport import stream_motion as S

log = get_logger(__name__)

_RAD = np.pi / 180.0


def limits_from_tables(tables: dict, dof: int, payload: str) -> JointLimits:
    """Each axis's most restrictive table entry (FANUC documents no mapping from entry to speed), in rad."""
    col = 1 if payload == "full" else 0
    lim = {k: tables[k][:dof, col, :].min(axis=1) * _RAD for k in S.ThresholdKind}
    for kind, v in lim.items():
        if np.any(v <= 0) or not np.all(np.isfinite(v)):
            axis = int(np.argmin(v)) + 1
            raise PreflightError(f"the controller's {kind.name.lower()} table for J{axis} is {v[axis - 1] / _RAD:g}: "
                                 "no motion is allowed (check the J519 set-up)")
    return JointLimits(tuple(lim[S.ThresholdKind.VELOCITY]), tuple(lim[S.ThresholdKind.ACCELERATION]),
                       tuple(lim[S.ThresholdKind.JERK]))


def robot_status_of(st: S.StatusPacket, streaming: bool) -> RobotStatus:
    """Stream Motion's status bytes as the protocol-neutral ``RobotStatus``."""
    stop = StopCause.NONE
    detail = ""
    if st.robot_status & S.RobotStatusBits.IN_ERROR:
        stop = StopCause.PROTECTIVE if st.contact_stop in (S.ContactStop.STOP, S.ContactStop.ESCP) else StopCause.ERROR
        detail = "controller in error" + (f", contact stop {st.contact_stop.name}" if st.contact_stop else "")
    elif streaming and not st.status & S.Status.MOTION_POSSIBLE:
        stop, detail = StopCause.ERROR, "motion no longer possible"
    e_stop = bool(st.robot_status & S.RobotStatusBits.E_STOPPED)
    code = int(st.status) | int(st.robot_status) << 8 | int(st.contact_stop) << 16
    return RobotStatus(ready=bool(st.status & S.Status.MOTION_POSSIBLE), in_motion=bool(st.status & S.Status.IN_MOTION),
                       stop=StopCause.E_STOP if e_stop and stop is StopCause.NONE else stop, e_stopped=e_stop,
                       teach_pendant_enabled=bool(st.robot_status & S.RobotStatusBits.TP_ENABLED),
                       safety_scale=float(st.safety_scale) if st.safety_scale > 0 else 1.0, code=code, detail=detail)


class StreamMotionRobot(Robot):
    one_command_per_status = True  # the controller takes one command per status; a second would move q_cmd twice

    def __init__(self, cfg: StreamMotionConfig, robot: RobotDescription, joint_speed_scale: float, dt: float, *,
                 wrench_from_status: bool = False, transport: Transport | None = None):
        super().__init__(limits=robot.joint_limits(joint_speed_scale), dt=dt)
        self.cfg = cfg
        self.desc = robot
        self.scale = joint_speed_scale
        self.wrench_from_status = wrench_from_status
        self._transport = transport
        self.session: StreamMotionSession | None = None
        self.q_cmd: np.ndarray | None = None
        self._prev: tuple[np.ndarray, int, int] | None = None  # q, time stamp (ms), seq of the last status
        self._streaming = False
        self.info: dict = {}
        self.dry = StreamCheck(robot.joint_limits(1.0), dt)  # what the stream would mean to the controller
        self._q_step_max = np.array(robot.qdot_max) * dt * 1.5  # a joint step no real status can show in one cycle
        self.rx_implausible = 0
        self.rx_duplicate = 0
        self.start_commands_held = 0  # commands held at a stream's start: each answered a status already passed
        self._in_step = False  # a command of this stream has gone out in time (no newer status in, its own fresh)
        self._rx_kept: dict = {}
        self._v_sent = np.zeros(robot.dof)
        self.commands_not_taken = 0

    @property
    def is_connected(self) -> bool:
        return self.session is not None

    # ------------------------------------------------------------------ pre-flight and start
    def connect(self, timeout_s: float | None = None) -> RobotState:
        cfg = self.cfg
        t = self._transport or UdpTransport(cfg.robot_host, cfg.robot_port)
        s = StreamMotionSession(t, cfg.version, cfg.connect_timeout_s)
        self.session = s
        try:
            s.stop()  # as FANUC's client: a stale stream of an earlier client ends first
            cap = s.get_capability()
            if cap.available_version not in S.SUPPORTED_VERSIONS:
                raise PreflightError(f"the controller speaks Stream Motion version {cap.available_version}; this "
                                     f"runtime speaks {', '.join(map(str, S.SUPPORTED_VERSIONS))}")
            if abs(cap.sampling_rate_ms - self.dt * 1000.0) > 1e-6:
                raise PreflightError(f"the controller cycles every {cap.sampling_rate_ms} ms but controller.period_s is "
                                     f"{self.dt * 1000:g} ms: set controller.period_s to {cap.sampling_rate_ms / 1000:g}")
            tables = s.thresholds(self.desc.dof)
            limits = limits_from_tables(tables, self.desc.dof, cfg.payload)
            self.limiter = JointLimiter(limits.scaled(self.scale, self.scale, self.scale), self.dt)
            self.qdot_max = np.asarray(self.limiter.limits.velocity)
            self.dry = StreamCheck(limits, self.dt)
            if cfg.start_move is not None:
                s.set_capability(cfg.start_move)
            self.info = {"version": cap.available_version, "cycle_ms": cap.sampling_rate_ms, "start_move": cap.start_move,
                         "velocity_deg_s": np.round(np.array(limits.velocity) / _RAD, 3).tolist(),
                         "acceleration_deg_s2": np.round(np.array(limits.acceleration) / _RAD, 3).tolist(),
                         "jerk_deg_s3": np.round(np.array(limits.jerk) / _RAD, 3).tolist()}
            log.info("stream_motion_preflight", **self.info)
            first = self._await_ready(s)
        except BaseException:
            try:
                s.stop()  # a refused start leaves no stream running
            finally:
                self._close()
            raise
        self._streaming = True
        self._start_stream()
        self._answered_seq, self._v_sent, self._in_step = None, np.zeros(self.desc.dof), False
        self.q_cmd = first.q.copy()  # the commanded position starts at the measured one
        return self._deliver(first)

    def _await_ready(self, s: StreamMotionSession) -> RobotState:
        s.start()
        end = time.monotonic() + self.cfg.connect_timeout_s
        last_start = time.monotonic()
        seen = None
        while time.monotonic() < end:
            st = s.newest_status(0.05)
            if st is None:
                if seen is None and time.monotonic() - last_start > 0.2:
                    s.start()
                    last_start = time.monotonic()
                continue
            seen = st
            if st.robot_status & S.RobotStatusBits.E_STOPPED:
                raise PreflightError("the controller is e-stopped: release the e-stop and reset the alarm")
            if st.robot_status & S.RobotStatusBits.TP_ENABLED:
                raise PreflightError("the teach pendant is enabled: disable it (the runtime cannot command the arm)")
            if st.robot_status & S.RobotStatusBits.IN_ERROR:
                raise PreflightError("the controller is in error: reset its alarm first")
            if self.wrench_from_status and (st.force is None or st.fs_type not in (S.FS_EMBEDDED, S.FS_EXTERNAL)):
                raise PreflightError(f"the controller's status carries no F/T reading (version {st.version}, fs_type "
                                     f"0x{st.fs_type:x}): configure its force sensor, or use a Net F/T box (--ft rdt)")
            if st.status & S.Status.MOTION_POSSIBLE:
                return self._state(st)
        if seen is None:
            raise RobotError(f"no status from the controller at {self.cfg.robot_host}:{self.cfg.robot_port} within "
                             f"{self.cfg.connect_timeout_s:g} s after START (is STREAM_MOTN running?)")
        raise PreflightError("the controller streams, but never reports motion possible (is STREAM_MOTN running, "
                             "and nothing else holding the arm?)")

    # ------------------------------------------------------------------ the stream
    def _state(self, st: S.StatusPacket) -> RobotState:
        now = time.perf_counter_ns()
        q = np.radians(np.array(st.joint_deg[: self.desc.dof], dtype=float))
        qdot = np.zeros_like(q)
        if self._prev is not None:
            q0, t0, s0 = self._prev
            gap = (st.seq - s0) & 0xFFFFFFFF
            h = (st.time_stamp_ms - t0) * 1e-3 if st.time_stamp_ms > t0 else max(1, gap) * self.dt
            qdot = (q - q0) / h
        self._prev = (q, st.time_stamp_ms, st.seq)
        # the command that answered the previous status (if one did): taken, or not (late, lost); the loop judges the
        # link by it
        answered = self._streaming and self._answered_seq == (st.seq - 1) & 0xFFFFFFFF
        taken = bool(st.status & S.Status.COMMAND_RECEIVED) if answered else None
        self.commands_not_taken += taken is False
        if self.wrench_from_status and st.force is not None and st.fs_type in (S.FS_EMBEDDED, S.FS_EXTERNAL):
            wrench, src = np.array(st.force, dtype=float), WrenchSource.ROBOT
        else:
            wrench, src = np.zeros(6), WrenchSource.NONE
        return RobotState(seq=st.seq, time_s=st.time_stamp_ms * 1e-3, status=robot_status_of(st, self._streaming), q=q,
                          qdot=qdot, wrench=wrench, received_ns=now, wrench_source=src, command_taken=taken)

    def _plausible(self, st: S.StatusPacket) -> bool:
        """Stream Motion has no checksum: a status whose joints moved more than the speed limits allow is not believed."""
        if self._prev is None:
            return True
        q = np.radians(np.array(st.joint_deg[: self.desc.dof], dtype=float))
        gap = max(1, (st.seq - self._prev[2]) & 0xFFFFFFFF)
        return gap < 1 << 16 and bool(np.all(np.abs(q - self._prev[0]) <= self._q_step_max * gap))

    def _read_state(self, timeout_s: float = 0.0, due_ns: int | None = None, spin_s: float = 0.0003) -> RobotState | None:
        """The newest new status; a duplicated, older or implausible one is dropped and the wait goes on.

        With a rehearsal (``loop.rehearse_s``) and the status's due time, the wait breaks ``rehearse_s`` before it is
        due for the tick's code once, or (``rehearse_repeat``) again and again until the status is in.
        """
        if self.session is None:
            raise RobotError("read_state: not connected")
        clock = time.perf_counter_ns if self.rehearsal is None else self.rehearsal.clock  # (a test's, injected)
        end = clock() + int(timeout_s * 1e9)
        rehearse_at = self._rehearsal_at(due_ns)
        while True:
            wait = max(0, end - clock()) * 1e-9
            if rehearse_at is not None:
                now = clock()
                if now >= rehearse_at:
                    rehearse_at = self._run_rehearsal(now)
                    wait = 0.0
                else:
                    wait = min(wait, (rehearse_at - now) * 1e-9)
            st = self.session.newest_status(wait)
            if st is None:  # time up, a rehearsal due, or only datagrams that were no status (counted by the session)
                if clock() >= end:
                    return None
                continue
            if self._prev is not None and st.seq == self._prev[2]:
                self.rx_duplicate += 1  # the same status twice (a duplicated datagram): answered once already
            elif not self._plausible(st):
                self.rx_implausible += 1  # an older status (reordered) or a corrupted one
            else:
                return self._state(st)
            if clock() >= end:
                return None

    def send_velocity(self, seq: int, qdot, *, last: bool = False) -> np.ndarray:
        """As ``Robot.send_velocity``; but until a command of the stream has gone out in time, one that may be late (a
        newer status already in, or its status arrived more than half a cycle ago: the process stalled) holds the start
        position. The controller drops an answer to a status it has passed; a step counted here but not there would
        make the first command it takes two steps (or, with the statuses gone by, more) from the start in one cycle,
        a jerk beyond its tables. Later in the stream a dropped step is what the controller's reference coasts
        meanwhile, as ``_send`` counts it."""
        if not self._in_step and self._streaming and not last:
            arrived = self.status_arrival_ns()  # the kernel's stamp of the status answered (0: not known)
            if self.status_waiting() or (arrived and time.perf_counter_ns() - arrived > self.dt * 5e8):
                if not self.start_commands_held:
                    log.warning("stream_motion_start_late", seq=seq, action="held at the start until a command "
                                "answers the newest status")
                self.start_commands_held += 1
                qdot = np.zeros(self.desc.dof)
            else:
                self._in_step = True
        return super().send_velocity(seq, qdot, last=last)

    def _send(self, seq: int, qdot: np.ndarray, last: bool) -> None:
        gap = 1 if self._answered_seq is None else (seq - self._answered_seq) & 0xFFFFFFFF
        if 1 < gap < 100:  # statuses went by unanswered: the controller went on at the last velocity meanwhile
            self.q_cmd = self.q_cmd + self._v_sent * self.dt * (gap - 1)
        self._v_sent = qdot
        self.q_cmd = self.q_cmd + qdot * self.dt
        self.dry.feed(qdot)
        self.session.command(seq, np.degrees(self.q_cmd).tolist(), last=last, motion=not self.cfg.dry_run)

    def status_waiting(self) -> bool:
        if self.session is None:
            return False
        waiting = getattr(self.session.t, "waiting", None)  # optional in a Transport (a scripted one may not tell)
        return waiting is not None and waiting()

    def status_arrival_ns(self) -> int:
        s = self.session
        arrival = None if s is None or not s.newest_read_last else getattr(s.t, "arrival_ns", None)  # optional
        return arrival() if arrival is not None else 0

    def _rehearse_wire(self, qdot: np.ndarray) -> None:
        if self.session is not None and self._prev is not None:
            self.session.rehearse_command(self._prev[2], np.degrees(self.q_cmd + qdot * self.dt).tolist())

    def _finish(self) -> None:
        s = self.session
        if s is None:
            return
        try:
            if self._streaming and self._prev is not None:
                st = self._read_state(3 * self.dt)  # the last command answers a status not answered yet
                if st is not None or self._prev[2] != self._answered_seq:
                    seq = st.seq if st is not None else self._prev[2]
                    self._send(seq, np.zeros(self.desc.dof), last=True)  # at rest: where the stream stands
                    s.newest_status(min(1.0, 10 * self.dt))  # the controller acknowledges the last command
            s.stop()
        finally:
            self._rx_kept = dict(s.rx)
            log.info("stream_motion_stopped", **self._rx_kept)
            self._close()

    def _close(self) -> None:
        self._streaming = False
        if self.session is not None:
            self.session.t.close()
            self.session = None
        self._prev = None

    def disconnect(self) -> None:
        self._close()

    def counters(self) -> dict[str, int]:
        out = dict(self.session.rx) if self.session is not None else dict(self._rx_kept)
        out["implausible_status"] = self.rx_implausible
        out["duplicate_status"] = self.rx_duplicate
        out["start_commands_held"] = self.start_commands_held
        out["commands_not_taken"] = self.commands_not_taken
        out.update({f"would_send_peak_{k}_ratio": round(v, 4) for k, v in self.dry.peak.items()})
        return {**out, **super().counters()}


def build(ctx) -> StreamMotionRobot:
    """The J519 link for the registry (robots/registry.py)."""
    from gac_runtime.model.registry import get_robot

    return StreamMotionRobot(ctx.settings, get_robot(ctx.robot.model), ctx.joint_speed_scale, ctx.period_s,
                             wrench_from_status=ctx.ft_source == "status")
