"""The fixed-rate GAC loop (`gac run`): explicit phases over one ``ControlStep`` per tick, one epilogue.

Phases of an episode:  BIAS (hold still, zero the F/T sensor) -> WAIT_GAINS (hold still until a gain source
talks, when configured) -> CONTROL (the law) -> stop (a last command and a stop packet, always, in ``finally``).

Pacing ``robot`` (default): the robot is the clock; the loop sleeps until shortly before the next status is
due, spins until it arrives and answers at once. ``fixed_rate``: the local clock, sleep then spin.
"""

from __future__ import annotations

import gc
import hashlib
import json
import os
import signal
import time
import traceback
import uuid
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from gac_runtime.common.config import to_dict
from gac_runtime.common.errors import IKError, PreflightError
from gac_runtime.common.log import get_logger
from gac_runtime.common.signals import stop_signals
from gac_runtime.common.realtime import apply_realtime
from gac_runtime.common.timing import Rate, SectionTimer, TickStats
from gac_runtime.control.arbiter import GainArbiter
from gac_runtime.control.ft import FtProcessor
from gac_runtime.control.gain_source import GainSource, PhaseSchedule
from gac_runtime.control.monitor import TaskMonitor, stall_reason
from gac_runtime.control.motion import arrived, joint_move_velocity
from gac_runtime.control.safety import Safety, SafetyConfig
from gac_runtime.control.step import RECORD, SECTIONS, SEND, ControlStep, RehearsalCut, TickResult
from gac_runtime.control.stop import StopReason, robot_stop_reason
from gac_runtime.control.task import Task, load_task, sample_start_configuration
from gac_runtime.core import geometry as G
from gac_runtime.core.laws import ACTUATION, make_law
from gac_runtime.core.redundancy import NullSpace
from gac_runtime.data.recorder import EpisodeRecorder, check_writable_dir
from gac_runtime.data.trajectory import Trajectory
from gac_runtime.model.kinematics import Kinematics
from gac_runtime.model.registry import get_robot
from gac_runtime.model.state import RobotState
from gac_runtime.robots.rehearsal import RehearsalSchedule
from gac_runtime.runtime.episode import Episode, Phase
from gac_runtime.robots.base import Robot, RobotError
from gac_runtime.robots.factory import make_robot as _make_link
from gac_runtime.runtime.config import RunConfig
from gac_runtime.runtime.gain_server import GainServer
from gac_runtime.runtime.summary import Progress, RunSummary
from gac_runtime.transport import gain_protocol as GP

log = get_logger(__name__)
REFLEX_MARGIN = 0.9  # the force stop at most this fraction of a robot's own collision threshold (Robot.collision_force_n)


def _no_cpu_clock() -> int:
    return 0


_ZERO6 = np.zeros(6)  # a twist or wrench of nothing (telemetry while waiting for gains)


def make_robot(cfg: RunConfig, task: Task | None) -> Robot:
    """The Robot the run config asks for (only that link's module is imported)."""
    return _make_link(cfg.robot, cfg.link, cfg.controller.joint_speed_scale, task, cfg.controller.period_s,
                      ACTUATION[cfg.controller.law])


def make_gain_source(cfg: RunConfig, mapping) -> GainSource:
    """The base gain source: the policy checkpoint if one is configured (torch only then), else the phase schedule."""
    if cfg.policy.checkpoint is not None:
        from gac_runtime.learning.policy import PolicySchedule, load_checkpoint

        ckpt = load_checkpoint(cfg.policy.checkpoint)
        ckpt.check(cfg.policy.input, mapping)  # PolicyError: a clear refusal, before any motion
        return PolicySchedule(ckpt, mapping)
    return PhaseSchedule(cfg.phase_schedule(), mapping)


class Runtime:
    """Runs episodes of a task on a ``Robot``."""

    def __init__(self, cfg: RunConfig, robot: Robot, task: Task | None = None, progress: Callable[[Progress], None] | None = None,
                 source: GainSource | None = None, *, keep_trajectory: bool = False,
                 on_tick: Callable[[float, RobotState, TickResult, np.ndarray], None] | None = None):
        """``source``: the base gain source (default: the config's policy checkpoint, else its phase schedule).

        ``keep_trajectory``: each episode's control ticks as arrays in ``trajectory`` (docs/python.md).
        ``on_tick(t, state, result, qdot_sent)``: called after each control tick's command has left.
        """
        self.cfg = cfg
        self.robot = robot
        self.task = task or load_task(cfg.task)
        self.desc = get_robot(cfg.robot.model)
        c = cfg.controller
        self.dt = c.period_s
        flange_T_tool = np.array(self.desc.flange_T_tool) if cfg.robot.tool is None else cfg.robot.tool.matrix()
        self.kin = Kinematics(self.desc, flange_T_tool, fast=c.fast_path and c.fast_kinematics)
        self.mapping = c.mapping.mapping()
        self.law_qdot_max = np.array(self.desc.qdot_max) * c.joint_speed_scale
        self.law = make_law(c.law, c.inertia, self.dt, self.law_qdot_max, c.dls.params(), fast=c.fast_path)
        self.source = make_gain_source(cfg, self.mapping) if source is None else source
        self.arbiter = GainArbiter(cfg.gain_channel, self.mapping, self.dt, fast=c.fast_path)
        self.ft = FtProcessor(cfg.ft, self.desc, flange_T_tool, self.dt, fast=c.fast_path)
        self.monitor = TaskMonitor(self.task, self.dt)
        null_space = NullSpace(self.desc.dof, self.law_qdot_max, c.null_space.params()) if self.desc.dof > 6 else None
        self.step = ControlStep(self.kin, self.ft, self.source, self.arbiter, self.law, Safety(self._safety(), fast=c.fast_path),
                                self.monitor, self.task, SectionTimer(SECTIONS, 1), null_space)
        if c.compiled_tick:
            why = self.step.compile_tick()
            if why is not None:
                log.info("compiled_tick_off", reason=why)
        self.progress = progress
        self.gain_server: GainServer | None = None
        self.recorder: EpisodeRecorder | None = None
        self.episode_index = 0
        self.extra_meta: dict = {}
        self._operator_mark: bool | None = None
        self._last_recording: Path | None = None  # the recording that ended last: a late mark goes there
        self.ep = Episode(TickStats(1), cfg.loop.taken_window)  # the current (or last) episode's state
        self.config_hash = hashlib.sha256(json.dumps(to_dict(cfg), sort_keys=True, default=str).encode()).hexdigest()[:16]
        self._stop_signal: int | None = None
        self.realtime: dict | None = None  # what loop.realtime got from the OS (applied, refused)
        self.keep_trajectory, self.on_tick = keep_trajectory, on_tick
        self._trajectory: Trajectory | None = None
        self.recording_error: str | None = None
        if cfg.record.dir is not None:
            check_writable_dir(cfg.record.dir)  # a bad record path is refused before anything moves
        self._period_ns = int(round(self.dt * 1e9))
        self._zero = np.zeros(robot.qdot_max.shape)
        self.torque = self.law.actuation == "torque"  # a torque law: holds and commands are joint torques
        # the tick's thread CPU time beside its wall time (a system call each, two a tick); not on an arm each command
        # advances (the in-process sim: its physics runs inside the tick's send; tick_cpu_us reads 0 there)
        self._cpu_ns = time.thread_time_ns if robot.clocked else _no_cpu_clock

    def _safety(self) -> SafetyConfig:
        """cfg.safety, its force stop kept below the robot's own collision reflex where the link sets one (a
        Franka's): the runtime ends the episode, named, before the robot's reflex does (it needs a recovery)."""
        s, reflex = self.cfg.safety, self.robot.collision_force_n
        if reflex is None or s.max_force_n < REFLEX_MARGIN * reflex:
            return s
        stop = round(REFLEX_MARGIN * reflex, 1)
        log.info("force_stop_below_reflex", max_force_n=stop, configured_n=s.max_force_n, robot_reflex_n=reflex,
                 note=f"the force stop at {stop:g} N, {REFLEX_MARGIN:.0%} of the robot's collision threshold")
        return replace(s, max_force_n=stop)

    # ------------------------------------------------------------------ gain channel, recording
    def open_gain_channel(self) -> GainServer | None:
        """Bind the gain channel (once; it serves every episode of this runtime)."""
        if self.gain_server is None and self.cfg.gain_channel.enabled:
            self.gain_server = GainServer(self.cfg.gain_channel, self.arbiter)
        return self.gain_server

    def close(self) -> None:
        self.robot.release()
        if self.recorder is not None:
            self.recorder.abandon()
            self.recorder = None
        if self.gain_server is not None:
            self.gain_server.close()
            self.gain_server = None

    def _start_recording(self) -> None:
        rc = self.cfg.record
        if rc.dir is None or self.recorder is not None:
            return
        from gac_runtime import __version__

        # unique per episode, whatever runs in parallel: never overwrite a recording (the file opens with "xb")
        name = f"{self.task.name}_{time.strftime('%Y%m%d-%H%M%S')}_{os.getpid()}_{self.episode_index:05d}_{uuid.uuid4().hex[:8]}.gacrec"
        meta = {
            "task": self.task.name, "task_source": self.task.source, "robot": self.desc.name, "law": self.law.name,
            "period_s": self.dt,
            "episode_index": self.episode_index, "config_hash": self.config_hash, "software_version": __version__,
            "mapping": self.mapping.to_dict(), "started_unix": time.time(), "link": self.cfg.link.kind,
            "gain_source": self.source.name, "max_force_n": self.step.safety.cfg.max_force_n,
            "hole_pose": self.task.hole_pose.tolist(),
            "phases": [p.name for p in getattr(self.source, "phases", ())],  # what a record's phase index names
            **self.extra_meta,
        }
        for k, v in self.robot.episode_info().items():  # e.g. the in-process robot's start seed
            meta.setdefault(k, v)
        try:
            self.recorder = EpisodeRecorder(Path(rc.dir) / name, meta, rc.flush_s, dof=self.desc.dof)
        except OSError as e:
            self._recording_failed(e)
            return
        self._operator_mark = None
        self._rec_sources = np.zeros(len(GP.SOURCES), dtype=np.int64)  # ticks recorded per gain source

    def _recording_failed(self, e: OSError) -> None:
        """A write error: recording stops, the loop goes on safely, the summary says so."""
        self.recording_error = f"recording stopped: {e}"
        log.error("recording_failed", error=str(e))
        if self.recorder is not None:
            try:
                self.recorder.abandon()
            except OSError:
                pass
            self.recorder = None

    def _stop_recording(self, outcome: dict) -> None:
        if self.recorder is not None:
            counts = {name: int(n) for name, n in zip(GP.SOURCES, self._rec_sources) if n}
            # who set the gains: the base source's name if it did most ticks, else the channel's ("udp": a tuner, an
            # expert or a policy over UDP; "hold"; "safe")
            top = max(counts, key=counts.get) if counts else "base"
            try:
                self.recorder.close({**outcome, "operator_mark": self._operator_mark, "gain_sources": counts,
                                     "gain_source": self.source.name if top == "base" else top})
                self._last_recording = self.recorder.path
            except OSError as e:
                self._recording_failed(e)
            self.recorder = None

    def _mark(self, success: bool) -> None:
        """The operator's verdict: on the recording open, else on the one that just ended (its trailer rewritten)."""
        if self.recorder is not None:
            self._operator_mark = success
            log.info("operator_mark", success=success, episode=str(self.recorder.path), applied_to="open recording")
        elif self._last_recording is not None:
            try:
                EpisodeRecorder.amend_outcome(self._last_recording, operator_mark=success)
                log.info("operator_mark", success=success, episode=str(self._last_recording), applied_to="ended recording")
            except (OSError, ValueError) as e:
                log.warning("operator_mark_not_applied", success=success, error=str(e))
        else:
            log.warning("operator_mark_not_applied", success=success, error="no recording open or ended in this run")

    def _poll_gains(self, server: GainServer | None) -> None:
        """The gain channel's datagrams (gains, subscriptions, the operator's controls), read between ticks: never
        between a status and its command."""
        if server is not None:
            server.poll(time.monotonic())
            if server.controls:
                self._handle_controls(server)

    def _handle_controls(self, server: GainServer) -> None:
        for f in server.controls:
            if f & GP.GainFlags.MARK_SUCCESS:
                self._mark(True)
            if f & GP.GainFlags.MARK_FAILURE:
                self._mark(False)
            if f & GP.GainFlags.RECORD_START:
                self.ep.operator_started = True  # an operator-paced episode waiting at its start pose begins
                self._start_recording()
            if f & GP.GainFlags.RECORD_STOP:
                self._stop_recording({"success": None, "stop_reason": "operator_stopped_recording"})

    # ------------------------------------------------------------------ signals
    def request_stop(self, signum: int = signal.SIGINT) -> None:
        self._stop_signal = signum

    @property
    def stop_signal(self) -> int | None:
        return self._stop_signal

    # ------------------------------------------------------------------ episodes
    def run(self) -> RunSummary:
        """One episode. A gain channel opened here is closed here (``run_episodes`` keeps one open)."""
        gc_was_enabled = gc.isenabled()
        opened_here = self.gain_server is None
        try:
            with stop_signals(self.request_stop):
                return self._run()
        finally:
            if opened_here:
                self.close()
            if gc_was_enabled:
                gc.enable()

    def run_episodes(self, n: int | None, on_episode: Callable[[int, RunSummary], None] | None = None) -> list[RunSummary]:
        """Run ``n`` episodes (None: until a signal); each is a new session with the robot."""
        out = []
        self.open_gain_channel()
        try:
            while n is None or len(out) < n:
                s = self.run()
                out.append(s)
                if on_episode is not None:
                    on_episode(self.episode_index, s)
                self.episode_index += 1
                if s.stop_reason in (StopReason.SIGNAL, StopReason.NO_ROBOT, StopReason.PREFLIGHT):
                    break
                if s.recording_error is not None:  # a recording that cannot be written ends the run: no more episodes
                    log.error("run_stopped_recording_failed", episodes=len(out), error=s.recording_error)
                    break
                self.robot.disconnect()
        finally:
            self.close()
        return out

    # ------------------------------------------------------------------ the loop
    SIGNAL_SLICE_S = 0.05  # a wait for a status longer than this is cut into slices, a signal looked for between them

    def _next_state(self, rate: Rate | None, timeout_s: float, last: RobotState) -> tuple[RobotState | None, int]:
        """The next status and the wake-up lateness (ns): on the local clock, or the robot's."""
        if rate is not None:
            return self.robot.read_state(0.0), 0
        # the next status is due a period after the last one arrived: its arrival at the socket where the link can tell,
        # so that a late wake-up for one status does not make the next one look early
        due = (self.ep.arrived_ns or last.received_ns) + self._period_ns
        # waited in slices: a signal (Ctrl-C) ends a long wait for a status at once, not when the stale limit is up
        end = time.monotonic() + timeout_s
        state = self.robot.read_state(min(timeout_s, self.SIGNAL_SLICE_S), due_ns=due, spin_s=self.cfg.loop.spin_s)
        while state is None and self._stop_signal is None and (left := end - time.monotonic()) > 0:
            state = self.robot.read_state(min(left, self.SIGNAL_SLICE_S))
        if state is None:
            return None, 0
        if state.seq - last.seq > 1:  # a status came and went without an answer from us
            self.ep.robot_misses += 1
        return state, max(0, state.received_ns - due)

    def _send(self, seq: int, qdot: np.ndarray) -> np.ndarray:
        """A velocity command; under a torque law only holds come here (zero velocity: hold the joints)."""
        if self.torque:
            self._send_torque(seq, self._hold_torque())
            return self._zero
        return self._stamped(self.robot.send_velocity(seq, qdot))

    def _send_torque(self, seq: int, tau: np.ndarray) -> np.ndarray:
        return self._stamped(self.robot.send_torque(seq, tau))

    def _stamped(self, sent: np.ndarray) -> np.ndarray:
        """Note when (wall and thread CPU) the tick's command left: the tick's timing ends here."""
        self.ep.t_sent = time.perf_counter_ns()
        self.ep.c_sent = self._cpu_ns()
        return sent

    def _rehearse(self) -> None:
        """The tick's computations on the last state, then the send path's, changing nothing (loop.rehearse_s).

        An optimisation only: if it fails, rehearsals end for the episode (one warning) and the loop goes on without them.
        """
        waiting = self.robot.status_waiting
        try:
            self.step.rehearse(self.ep.last_state, self.ep.control_ticks * self.dt, waiting)
            if not waiting():
                self.robot.rehearse_send()
        except RehearsalCut:  # the status is in: the tick it rehearsed for is due now
            self.robot.rehearsals_cut += 1
        except Exception as e:  # noqa: BLE001 - a warm-up must never stop the arm
            self.robot.rehearsal.stop()
            log.warning("rehearsal_failed", error=f"{type(e).__name__}: {e}", action="rehearsals off for this episode")

    def _hold_torque(self) -> np.ndarray:
        """Torques that hold the joints where the hold began: G(q) (unless the robot compensates gravity itself) and a
        critically damped joint hold (2 Hz on each joint's inertia in the model)."""
        s = self.ep.last_state
        q, qdot = np.asarray(s.q, dtype=float), np.asarray(s.qdot, dtype=float)
        if self.ep.q_hold is None:
            self.ep.q_hold = q.copy()
        w = 2.0 * np.pi * 2.0
        m = self.kin.inertia_diagonal(q)
        hold = m * (w * w * (self.ep.q_hold - q) - 2.0 * w * qdot)
        return hold if self.desc.torque.gravity_compensated else self.kin.gravity(q) + hold

    def _run(self) -> RunSummary:
        """One episode: its state, the pre-flight, the connect, the ticks until a stop, the summary."""
        ep = self._begin_episode()
        server = self.open_gain_channel()
        refused = self._preflight(ep, server)
        if refused is None:
            state, refused = self._connect(ep)
        if refused is not None:
            return self._summary(*refused, ep.stats, 0, None)
        rate = None if self.cfg.loop.pacing == "robot" else Rate(self.dt, self.cfg.loop.spin_s)
        reason, message = self._ticks_until_stop(ep, state, server, rate)
        return self._end_episode(ep, reason, message, rate)

    def _begin_episode(self) -> Episode:
        """A new episode's state (its tick statistics sized for its time limit), the step and the arbiter reset."""
        cfg, task, dt = self.cfg, self.task, self.dt
        self.step.warm_up(self.desc.q_home)
        bias_ticks = int(round(cfg.ft.bias_duration_s / dt))
        max_ticks = int(np.ceil(task.cfg.time_limit_s / dt)) + bias_ticks + 10
        if cfg.episode.reset == "move":
            max_ticks += int(np.ceil(cfg.episode.timeout_s / dt))
        self._trajectory = Trajectory(max_ticks, self.desc.dof) if self.keep_trajectory else None
        self.step.timer = SectionTimer(SECTIONS, max_ticks)
        self.step.reset()
        self.arbiter.new_episode()
        self.ep = Episode(TickStats(max_ticks), cfg.loop.taken_window, bias_ticks=bias_ticks,
                          every=max(1, int(round(cfg.loop.progress_s / dt))),
                          phase=Phase.BIAS if bias_ticks > 0 else Phase.WAIT_GAINS)
        return self.ep

    def _preflight(self, ep: Episode, server: GainServer | None) -> tuple[StopReason, str] | None:
        """Before anything moves: the episode's settings fit the law and the channel, its goal (and a real arm's start
        pose) is within reach, the real-time settings took. A refusal: (PREFLIGHT, why)."""
        cfg, task = self.cfg, self.task
        if self.torque and cfg.episode.reset == "move":
            return StopReason.PREFLIGHT, (f"episode.reset: move is a velocity-servoed arm's (law {self.law.name} is a "
                                          "torque law): use place")
        if cfg.episode.paced and server is None:
            return StopReason.PREFLIGHT, ("episode.paced: the operator starts each episode over the gain channel, which "
                                          "is off (drop --no-gain-channel)")
        self.step.g_d = task.given_goal(np.random.default_rng(
            [cfg.episode.seed, self.episode_index, 2 if cfg.episode.seed_stream == "train" else 3]))
        if self.step.g_d is not task.g_d:
            log.info("hole_pose_error", episode=self.episode_index, task=task.name,
                     **_pose_error(task.g_d, self.step.g_d))
        try:
            q_goal = self.kin.inverse(self.step.g_d, np.array(self.desc.q_home))
            if cfg.episode.reset == "move":
                ep.phase, ep.reset_stage, ep.reset_ticks = Phase.RESET, "retract", 0
                ep.q_start = sample_start_configuration(
                    self.kin, task, np.random.default_rng([cfg.episode.seed, self.episode_index]), q_goal)
        except IKError as e:
            return StopReason.PREFLIGHT, f"task {task.name}: out of reach: {e}"
        if cfg.loop.realtime.asked and self.realtime is None:  # once per process, before the link connects
            try:
                self.realtime = apply_realtime(cfg.loop.realtime)
            except PreflightError as e:
                return StopReason.PREFLIGHT, f"loop.realtime: {e}"
        return None

    def _gc_held_off(self) -> bool:
        """loop.disable_gc, where a clock waits: a robot's own or the loop's. The in-process sim in lockstep waits for
        the runtime: a full collection before each of a study's trials would cost it time and buy nothing."""
        return self.cfg.loop.disable_gc and (self.robot.clocked or self.cfg.loop.pacing == "fixed_rate")

    def _connect(self, ep: Episode) -> tuple[RobotState | None, tuple[StopReason, str] | None]:
        """The link's first status (connecting if it is not), the law's actuation checked against it, the rehearsal
        schedule handed over: (state, None), or (None, why not)."""
        cfg, robot, dt = self.cfg, self.robot, self.dt
        if self._gc_held_off():  # before the first status: nothing slow may sit between it and the first command
            gc.collect()
            gc.disable()
        try:
            robot.open_devices()  # an F/T sensor streams before the robot does: nothing waits between them
            state = robot.connect() if not robot.is_connected else robot.read_state(dt * cfg.loop.stale_ticks)
        except PreflightError as e:
            return None, (StopReason.PREFLIGHT, str(e))
        except RobotError as e:
            return None, (StopReason.NO_ROBOT, str(e))
        if state is None:
            return None, (StopReason.NO_ROBOT, "no status from the robot")
        if self.law.actuation not in robot.actuations:  # known at connect (an arm's status says what it takes)
            robot.stop()
            plural = {"velocity": "velocities", "torque": "torques"}
            fix = ("for a torque-driven arm: --link sim --actuation torque, or gac emulator --actuation torque" if self.torque
                   else "drive it with --law gic|cic, or choose --actuation velocity")
            return None, (StopReason.PREFLIGHT, f"law {self.law.name} commands joint {plural[self.law.actuation]}; this "
                                                f"link takes joint {' and '.join(plural[a] for a in robot.actuations)} ({fix})")
        if self.torque:
            robot.use_torque()
        log.info("run_start", task=self.task.name, law=self.law.name, pacing=cfg.loop.pacing, period_s=dt, seq=state.seq)
        ep.last_state = state
        ep.arrived_ns = robot.status_arrival_ns()  # the robot's cadence, where the link can tell (else: reception)
        self.step.observe(state)  # g for the summary, even if nothing else happens
        if cfg.loop.pacing == "robot" and cfg.loop.rehearse_s > 0 and self.law.fast and not self.torque:
            if robot.rehearsal is None:  # the link is handed the schedule (kept across episodes: its count adds up)
                robot.rehearsal = RehearsalSchedule(self._rehearse, cfg.loop.rehearse_s, cfg.loop.rehearse_repeat)
            robot.rehearsal.active = True  # (a failure in the last episode switched it off for that one only)
        return state, None

    def _ticks_until_stop(self, ep: Episode, state: RobotState, server: GainServer | None,
                          rate: Rate | None) -> tuple[StopReason, str]:
        """Tick on each status (robot pacing) or each period (``rate``) until a stop; the robot's own stop last."""
        cfg, robot, dt = self.cfg, self.robot, self.dt
        stats, timer, paced_by_robot = ep.stats, self.step.timer, rate is None
        if rate is not None:
            rate.start()
        late = 0
        reason, message = StopReason.TIME_LIMIT, f"time limit {self.task.cfg.time_limit_s:g} s reached"
        try:
            self._poll_gains(server)
            while True:
                if self._stop_signal is not None:
                    reason, message = StopReason.SIGNAL, f"stopped by signal {signal.Signals(self._stop_signal).name}"
                    break
                if ep.ticks > 0:
                    state, robot_late = self._next_state(rate, dt * cfg.loop.stale_ticks, ep.last_state)
                    if state is None and self._stop_signal is not None:
                        continue  # the signal came while waiting: the top of the loop ends the episode
                    if rate is None:
                        late = robot_late
                # its CPU time beside the wall time (what the hypervisor took shows as the difference), read first: the
                # read is a system call, left out of the wall time it would lengthen
                c0 = self._cpu_ns()
                t0 = time.perf_counter_ns()  # a tick is timed from the state in hand to the command sent
                ep.t_sent = ep.arrived_ns = 0
                timer.start(t0)
                stop = self._tick(state, server, paced_by_robot)
                # --- epilogue: a tick counts unless a fault or a signal cut it short
                if stop is None or stop[0].is_task_outcome:
                    ep.ticks += 1
                    if ep.t_sent:
                        stats.add(ep.t_sent - t0, late, ep.c_sent - c0)
                        arrived = robot.status_arrival_ns()  # asked now that the command has left
                        if arrived and 0 <= ep.t_sent - arrived < 1_000_000_000:  # (a stepped wall clock: not timed)
                            stats.add_reply(ep.t_sent - arrived)
                            ep.arrived_ns = arrived
                    else:
                        stats.add(time.perf_counter_ns() - t0, late, self._cpu_ns() - c0)
                if stop is not None:
                    reason, message = stop
                    break
                self._poll_gains(server)  # after the command has left: what came in applies from the next status on
                if rate is not None:
                    late = rate.wait()
        except RobotError as e:  # the link failed mid-motion (a vendor library's error): a fault, the summary written
            reason, message = StopReason.ROBOT_ERROR, str(e)
            log.error("tick_robot_error", tick=ep.ticks, error=str(e))
        except Exception as e:  # noqa: BLE001 - a bug in a tick: the arm is stopped below, the episode ends as a fault
            reason, message = StopReason.INTERNAL_ERROR, f"internal error in tick {ep.ticks}: {type(e).__name__}: {e}"
            log.error("tick_internal_error", tick=ep.ticks, error=f"{type(e).__name__}: {e}",
                      traceback=traceback.format_exc())
        finally:
            if self._gc_held_off():
                gc.enable()
            try:
                robot.stop()
            except Exception as e:  # noqa: BLE001 - the stop must not mask the outcome
                log.error("robot_stop_failed", error=str(e))
        return reason, message

    def _end_episode(self, ep: Episode, reason: StopReason, message: str, rate: Rate | None) -> RunSummary:
        """The summary (a stall named), the recording's outcome trailer written."""
        stall = self._stall() if reason in (StopReason.TIME_LIMIT, StopReason.STUCK) else None
        if stall is not None:
            message = f"{message}; stalled: {stall}"
            log.warning("episode_stalled", reason=stall)
        summary = self._summary(reason, message, ep.stats, ep.ticks, rate)
        summary.stall = stall
        self._stop_recording({"success": summary.success, "stop_reason": str(reason), "message": message,
                              "time_to_success_s": ep.t_success, "peak_force_n": self.step.peak_force, "ticks": ep.ticks})
        summary.recording_error = self.recording_error  # a write error at the episode's last flush counts too
        log.info("run_done", success=summary.success, stop_reason=str(reason), message=message, ticks=ep.ticks,
                 deadline_misses=summary.deadline_misses)
        return summary

    def _tick(self, state: RobotState | None, server: GainServer | None, paced_by_robot: bool) -> tuple[StopReason, str] | None:
        """One tick: the state's checks, kinematics, the gain channel, then the current phase's handler."""
        if state is None:
            self.ep.stale += 1
            self.ep.stale_total += 1
            n = self.cfg.loop.stale_ticks
            if self.ep.stale >= n or paced_by_robot:  # robot pacing waited stale_ticks already
                self._send(self.ep.last_state.seq, self._zero)
                return StopReason.STALE_STATE, (f"robot link lost: no new status for {n} ticks ({n * self.dt * 1e3:.0f} ms); "
                                                "commanded zero velocity")
            return None
        self.ep.stale = 0
        self.ep.last_state = state
        if state.status.stopped:
            return robot_stop_reason(state.status.stop, state.status.detail)
        if state.command_taken is not None:
            ep = self.ep
            if ep.note_taken(state.command_taken) > self.cfg.loop.max_not_taken:
                self._send(state.seq, self._zero)
                return StopReason.LINK_DEGRADED, (f"robot link degraded: the controller did not take {ep.not_taken} of "
                                                  f"the last {len(ep.taken)} commands (late or lost); commanded zero velocity")
        if state.sensor_fault is not None:
            self._send(state.seq, self._zero)
            return StopReason.FT_FAULT, f"F/T sensor: {state.sensor_fault}; decelerating to rest"
        if self.ep.phase is Phase.CONTROL and self.step.compiled is not None:
            return self._control(state, server)  # the kinematics are the compiled tick's
        self.step.observe(state)
        if self.ep.phase is Phase.RESET:
            return self._reset(state)
        if self.ep.phase is Phase.BIAS:
            return self._bias(state)
        if self.ep.phase is Phase.WAIT_GAINS:
            stop = self._wait_gains(state, server)
            if stop is not None or self.ep.phase is Phase.WAIT_GAINS:
                return stop
        return self._control(state, server)

    def _reset(self, state: RobotState) -> tuple[StopReason, str] | None:
        """A real arm to the episode's start: back along the tool axis, then a joint motion, both through the limiter."""
        e = self.cfg.episode
        self.ep.reset_ticks += 1
        if self.ep.reset_ticks * self.dt > e.timeout_s:
            self._send(state.seq, self._zero)
            return StopReason.RESET_FAILED, f"the arm did not reach the episode's start pose within {e.timeout_s:g} s"
        if self.ep.reset_stage == "retract":
            if self.ep.reset_ticks == 1:
                self.ep.p_retract0 = self.step.g[:3, 3].copy()
            if np.linalg.norm(self.step.g[:3, 3] - self.ep.p_retract0) < e.retract_m:
                V_b = np.array([0.0, 0.0, -e.retract_speed_m_s, 0.0, 0.0, 0.0])  # tool z points into the hole
                self._send(state.seq, np.linalg.lstsq(self.kin.jacobian_body(), V_b, rcond=None)[0])
                return None
            self.ep.reset_stage = "move"
        self._send(state.seq, joint_move_velocity(state.q, self.ep.q_start, self.robot.qdot_max * e.move_speed_scale))
        if arrived(state.q, self.ep.q_start, e.tolerance_rad, self.robot.limiter):
            log.info("episode_reset_done", episode=self.episode_index, ticks=self.ep.reset_ticks)
            self.ep.phase = Phase.BIAS if self.ep.bias_ticks > 0 else Phase.WAIT_GAINS
            self.ep.bias_start = self.ep.ticks + 1
        return None

    def _bias(self, state: RobotState) -> tuple[StopReason, str] | None:
        """Hold still and average the F/T reading (the sensor is zeroed at rest)."""
        why = self.step.bias_sample(state)
        self._send(state.seq, self._zero)
        if why is not None:
            return StopReason.FT_FAULT, f"F/T sensor: {why}; holding still"
        if self.ep.ticks - self.ep.bias_start >= self.ep.bias_ticks - 1:
            bias = self.ft.finish_bias()
            log.info("ft_bias_zeroed", samples=self.ep.bias_ticks, bias=np.round(bias, 3).tolist())
            self.ep.phase = Phase.WAIT_GAINS
        return None

    def _wait_gains(self, state: RobotState, server: GainServer | None) -> tuple[StopReason, str] | None:
        """Hold still until the gain source (an expert, a person's tuner) talks, when configured; else go on."""
        wait_s = self.cfg.gain_channel.wait_for_first_gain_s
        if self.cfg.episode.paced and server is not None:  # operator-paced: only the operator's start begins it
            if self.ep.operator_started:
                self.ep.phase = Phase.CONTROL
                return None
            wait_s = float("inf") if wait_s is None else wait_s
        elif wait_s is None or server is None or self.arbiter.gains_this_episode > 0:
            self.ep.phase = Phase.CONTROL
            return None
        # wall-clock time: in lockstep, simulated seconds pass far faster than a process starts
        now = time.monotonic()
        if self.ep.wait_since is None:
            self.ep.wait_since = now
        self._send(state.seq, self._zero)
        if now - self.ep.wait_since > wait_s:
            return StopReason.NO_GAIN_SOURCE, f"no gain packet within {wait_s:g} s (gain_channel.wait_for_first_gain_s)"
        if server.subscribers:
            e_hold = G.gcev(self.step.g, self.step.g_d, check=False)
            server.publish(now, lambda: self._telemetry(state, 0.0, e_hold, self.arbiter.safe_k, _ZERO6, _ZERO6))
        return None

    def _control(self, state: RobotState, server: GainServer | None) -> tuple[StopReason, str] | None:
        """The law's tick: compute, send, record; then the task monitor's verdict."""
        cfg, timer = self.cfg, self.step.timer
        if self.ep.control_ticks == 0 and cfg.record.auto:
            self._start_recording()
        t = self.ep.control_ticks * self.dt
        r: TickResult = self.step.control(state, t, time.monotonic())
        if r.stop is not None:
            self._send(state.seq, self._zero)
            if r.stop is StopReason.SUCCESS:
                self.ep.t_success = t
                self.ep.control_ticks += 1
            return r.stop, r.message

        # --- send: what leaves is what the robot link limited and sent; the law's state follows it (no wind-up)
        if self.torque:
            self._send_torque(state.seq, r.tau)
            self.ep.q_hold = None  # a later hold holds where the arm is then
            qdot = self._zero  # the recording format has no torque column: its q-dot command stays zero
        else:
            qdot = self._send(state.seq, r.qdot)
            if self.robot.limited:
                self.law.follow(self.step.J_b, self.step.g, qdot)
        if cfg.loop.pacing == "robot" and self.ep.t_sent - state.received_ns > self._period_ns:
            self.ep.robot_misses += 1  # the answer left after the robot's next cycle began
        timer.lap(SEND)

        # --- record and telemetry
        if self.recorder is not None:
            self._record(t, state, r, qdot)
        if self._trajectory is not None:
            self._fill(self._trajectory.row(), t, state, r, qdot)
            self._trajectory.commit()
        if self.on_tick is not None:
            self.on_tick(t, state, r, qdot)
        if server is not None and server.subscribers:
            server.publish(time.monotonic(), lambda: self._telemetry(state, t, r.e_G, r.k, r.d, r.T_e))
        timer.lap(RECORD)

        # --- task monitor: stuck, progress, time limit
        if self.monitor.stuck(self.step.g[:3, 3], t, r.depth):
            self.ep.control_ticks += 1
            return StopReason.STUCK, self.monitor.message
        if self.progress is not None and self.ep.control_ticks % self.ep.every == 0:
            self.progress(Progress(t, self.source.phase, r.depth, r.lateral, r.force, r.e_G))
        self.ep.control_ticks += 1
        if self.monitor.out_of_time(t):
            return StopReason.TIME_LIMIT, self.monitor.message
        return None

    # ------------------------------------------------------------------ outputs
    @property
    def trajectory(self) -> dict[str, np.ndarray] | None:
        """The last episode's control ticks as arrays (``keep_trajectory=True``), one row per tick."""
        return None if self._trajectory is None else self._trajectory.arrays()

    def _record(self, t: float, state: RobotState, r: TickResult, qdot: np.ndarray) -> None:
        row = self.recorder.row()
        self._fill(row, t, state, r, qdot)
        self._rec_sources[row["source"]] += 1
        try:
            self.recorder.commit()
        except OSError as e:
            self._recording_failed(e)

    def _fill(self, row, t: float, state: RobotState, r: TickResult, qdot: np.ndarray) -> None:
        """One record: the recorder's row layout, for the recording and the in-memory trajectory alike."""
        g = self.step.g
        row["t"] = t
        row["tick"] = self.ep.ticks
        row["robot_seq"] = state.seq
        row["status"] = state.status.code
        row["source"] = GP.SOURCES.index(self.arbiter.source)
        row["phase"] = self.source.index
        row["flags"] = 1 if r.law_scale < 1.0 else 0
        row["e_G"] = r.e_G
        row["e_C"] = G.cev(g, self.step.g_d, check=False)
        row["kp"] = r.k[:3]
        row["kr"] = r.k[3:]
        row["kd"] = r.d
        row["action"] = self.mapping.action(r.k)
        cmd = self.arbiter.commanded
        row["action_cmd"] = self.mapping.action(cmd) if cmd is not None and np.all(cmd > 0) else row["action"]
        row["q"] = state.q
        row["qdot"] = state.qdot
        row["qdot_cmd"] = qdot
        row["wrench_raw"] = state.wrench
        row["wrench"] = r.T_e
        row["g"] = g
        row["g_d"] = self.step.g_d

    def _telemetry(self, state: RobotState, t, e_G, k, d, T_e) -> GP.Telemetry:
        a = self.arbiter
        flags = GP.TelemetryFlags(0)
        if a.clamped:
            flags |= GP.TelemetryFlags.CLAMPED
        if a.slewing:
            flags |= GP.TelemetryFlags.SLEWING
        if self.recorder is not None:
            flags |= GP.TelemetryFlags.RECORDING
        if a.timed_out:
            flags |= GP.TelemetryFlags.TIMED_OUT
        if a.source in ("udp", "hold") and a.lease:
            flags |= GP.TelemetryFlags.LEASE
        return GP.Telemetry(
            self.ep.ticks, state.seq, t, state.status.code, a.source, a.last_seq, flags, tuple(e_G), tuple(k[:3]), tuple(k[3:]),
            tuple(d), tuple(a.req_k[:3]), tuple(a.req_k[3:]), tuple(T_e), dict(a.counters),
            self.gain_server.session if self.gain_server is not None else 0,
        )

    def _stall(self) -> str | None:
        """Why the episode made no progress (``control.monitor.stall_reason``), from its last state."""
        last = self.ep.last_state
        if last is None:
            return None
        q_min, q_max, _ = self.desc.limits()
        g = self.step.g
        distance = float(np.linalg.norm(g[:3, 3] - self.step.g_d[:3, 3]))
        return stall_reason(last.q, self.kin.jacobian_body(), q_min, q_max, distance, self.step.result.force,
                            self.cfg.controller.dls.sigma_threshold)

    def _summary(self, reason: StopReason, message: str, stats: TickStats, ticks: int, rate: Rate | None) -> RunSummary:
        timing = stats.summary()
        depth = lateral = float("nan")
        e_G = [float("nan")] * 6
        last = self.ep.last_state
        if last is not None:
            g = self.step.g
            depth, lateral = self.task.insertion(g)
            e_G = G.gcev(g, self.step.g_d, check=False).tolist()
        return RunSummary(
            success=reason is StopReason.SUCCESS,
            stop_reason=reason,
            message=message,
            task=self.task.name,
            law=self.law.name,
            ticks=ticks,
            duration_s=ticks * self.dt,
            time_to_success_s=self.ep.t_success if reason is StopReason.SUCCESS else None,
            deadline_misses=self.ep.robot_misses if rate is None else rate.overruns,
            stale_ticks=self.ep.stale_total,
            tick_compute_us=timing["tick_compute_us"],
            wake_late_us=timing["wake_late_us"],
            tick_cpu_us=timing["tick_cpu_us"],
            reply_us=timing["reply_us"],
            peak_force_n=self.step.peak_force if last is not None else 0.0,
            final_depth_m=depth,
            final_lateral_m=lateral,
            final_e_G=e_G,
            phase=self.source.phase,
            robot_cmd_missed=0 if last is None else last.cmd_missed,
            robot_cmd_stale=0 if last is None else last.cmd_stale,
            link=self.robot.counters(),
            gain_channel={n: int(self.arbiter.counters.get(n, 0)) for n in GP.COUNTER_NAMES + GP.COUNTER_NAMES_V3}
            if self.cfg.gain_channel.enabled else {},
            sections_us=self.step.timer.summary(),
            recording_error=self.recording_error,
            realtime=self.realtime or {},
        )


def _pose_error(g_true: np.ndarray, g_given: np.ndarray) -> dict:
    """How far the goal the controller was given lies from the true one: position (mm) and angle (deg)."""
    E = G.se3_inverse(g_true) @ g_given
    return {"position_mm": round(float(np.linalg.norm(E[:3, 3])) * 1e3, 3),
            "angle_deg": round(float(np.degrees(G.rotation_angle(E[:3, :3]))), 3)}
