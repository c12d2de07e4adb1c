"""The fixed-rate GAC loop (`gac run`): robot state -> F/T processing -> law -> command, with safety and timing.

One tick:  newest status (drained) -> kinematics g, J_b -> T_e from the F/T reading -> gains from the schedule
-> law (GAC or CAC) -> safety checks -> command answering that status -> bookkeeping -> wait for the deadline.

Pacing ``fixed_rate`` (default) runs on the local clock, sleeping until shortly before each deadline and
spinning; ``robot`` waits for each status instead (the robot is the clock: lockstep emulators and the
in-process robot run as fast as the loop can).
"""

from __future__ import annotations

import gc
import os
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from gac_runtime import geometry as G
from gac_runtime.admittance import make_law
from gac_runtime.config import ConfigValueError
from gac_runtime.ft import FtConfig, FtProcessor
from gac_runtime.gain_channel import GainArbiter, GainChannelConfig, GainServer
from gac_runtime.kinematics import Kinematics
from gac_runtime.recorder import EpisodeRecorder
from gac_runtime.log import get_logger
from gac_runtime.robots import get_robot
from gac_runtime.robots.base import Robot, RobotError, RobotState
from gac_runtime.robots.sim.config import SimRobotConfig
from gac_runtime.robots.udp.config import UdpRobotConfig
from gac_runtime.schedule import PhaseConfig, PhaseSchedule
from gac_runtime.schema import ControllerConfig, RobotConfig, Vec3, _positive
from gac_runtime.task import Task, load_task
from gac_runtime.timing import Rate, TickStats
from gac_runtime.transport import gain_protocol as GP
from gac_runtime.transport.protocol import StatusBits

log = get_logger(__name__)


# ----------------------------------------------------------------------------- configuration


@dataclass(frozen=True)
class LinkConfig:
    kind: Literal["udp", "sim"]  # udp: the protocol (emulator or relay); sim: in-process emulated robot
    udp: UdpRobotConfig = field(default_factory=UdpRobotConfig)
    sim: SimRobotConfig = field(default_factory=SimRobotConfig)


@dataclass(frozen=True)
class LoopConfig:
    period_s: float = 0.008  # must equal controller.period_s (the law's dt)
    pacing: Literal["fixed_rate", "robot"] = "fixed_rate"
    spin_s: float = 0.0003  # spin this long before each deadline instead of sleeping
    stale_ticks: int = 10  # this many ticks without a new status -> zero velocity, fault
    disable_gc: bool = True  # keep the garbage collector out of the loop
    progress_s: float = 0.5  # progress callback interval

    def __post_init__(self):
        _positive("period_s", self.period_s)
        if self.spin_s < 0 or self.spin_s >= self.period_s:
            raise ConfigValueError("spin_s", f"must be in [0, period_s), got {self.spin_s}")
        if self.stale_ticks < 1:
            raise ConfigValueError("stale_ticks", f"must be >= 1, got {self.stale_ticks}")


@dataclass(frozen=True)
class WorkspaceConfig:
    """Axis-aligned box (world frame, m) the tool point must stay in."""

    min: Vec3 = (0.15, -0.5, 0.02)
    max: Vec3 = (0.90, 0.5, 0.90)

    def __post_init__(self):
        if any(lo >= hi for lo, hi in zip(self.min, self.max)):
            raise ConfigValueError("min", f"each min must be below its max, got min={self.min} max={self.max}")


@dataclass(frozen=True)
class SafetyConfig:
    workspace: WorkspaceConfig = field(default_factory=WorkspaceConfig)
    max_force_n: float = 150.0  # contact force (compensated F/T) above this -> stop, fault
    max_tool_speed_m_s: float = 0.03  # the twist state is scaled down to this tool-point speed

    def __post_init__(self):
        _positive("max_force_n", self.max_force_n)
        _positive("max_tool_speed_m_s", self.max_tool_speed_m_s)


@dataclass(frozen=True)
class PolicyConfig:
    """A learned gain schedule as the base gain source (instead of ``schedule``)."""

    checkpoint: str | None = None  # path of a `gac train` checkpoint; null: use the phase schedule
    input: Literal["gcev", "cev"] = "gcev"  # what this runtime feeds the policy; must match the checkpoint


@dataclass(frozen=True)
class RecordConfig:
    """Demonstration recording: one file per episode under ``dir``."""

    dir: str | None = None  # null: no recording
    auto: bool = False  # record every episode from its first control tick (collection); else on RECORD_START
    flush_s: float = 0.1  # fsync at least this often (<= 0.1 s)

    def __post_init__(self):
        if not 0 < self.flush_s <= 0.1:
            raise ConfigValueError("flush_s", f"must be in (0, 0.1] s, got {self.flush_s}")


@dataclass(frozen=True)
class RunConfig:
    robot: RobotConfig
    link: LinkConfig
    task: str  # shipped task name or path to a task YAML
    controller: ControllerConfig
    loop: LoopConfig
    ft: FtConfig
    schedule: tuple[PhaseConfig, ...]
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    gain_channel: GainChannelConfig = field(default_factory=GainChannelConfig)
    record: RecordConfig = field(default_factory=RecordConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)

    def __post_init__(self):
        if abs(self.loop.period_s - self.controller.period_s) > 1e-12:
            raise ConfigValueError(
                "loop.period_s", f"must equal controller.period_s ({self.controller.period_s}), got {self.loop.period_s}"
            )
        if not self.schedule:
            raise ConfigValueError("schedule", "needs at least one phase")


# ----------------------------------------------------------------------------- results


@dataclass
class Progress:
    t: float
    phase: str
    depth_m: float
    lateral_m: float
    force_n: float
    e_G: np.ndarray


@dataclass
class RunSummary:
    success: bool
    stop_reason: str
    message: str
    task: str
    law: str
    ticks: int
    duration_s: float
    time_to_success_s: float | None
    deadline_misses: int
    stale_ticks: int
    tick_compute_us: dict[str, float]
    wake_late_us: dict[str, float]
    peak_force_n: float
    final_depth_m: float
    final_lateral_m: float
    final_e_G: list[float]
    phase: str
    robot_cmd_missed: int
    robot_cmd_stale: int
    link: dict[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return dict(self.__dict__)


class StopRequested(Exception):
    pass


# ----------------------------------------------------------------------------- the loop


FAULT_REASONS = ("no_gain_source", "stale_state", "robot_watchdog_stop", "robot_protective_stop", "robot_error", "force_limit", "workspace", "no_robot")


class Runtime:
    """Runs one episode of a task on a ``Robot``."""

    def __init__(self, cfg: RunConfig, robot: Robot, task: Task | None = None, progress: Callable[[Progress], None] | None = None):
        self.cfg = cfg
        self.robot = robot
        self.task = task or load_task(cfg.task)
        desc = get_robot(cfg.robot.model)
        self.desc = desc
        flange_T_tool = np.array(desc.flange_T_tool) if cfg.robot.tool is None else cfg.robot.tool.matrix()
        self.kin = Kinematics(desc, flange_T_tool)
        c = cfg.controller
        self.mapping = c.mapping.mapping()
        self.qdot_max = np.array(desc.qdot_max) * c.joint_speed_scale
        self.law = make_law(c.law, c.inertia, c.period_s, self.qdot_max, c.dls.params())
        self.ft = FtProcessor(cfg.ft, flange_T_tool, c.period_s)
        if cfg.policy.checkpoint is not None:
            from gac_runtime.policy import PolicySchedule, load_checkpoint

            ckpt = load_checkpoint(cfg.policy.checkpoint)
            ckpt.check(cfg.policy.input, self.mapping)  # PolicyError: a clear refusal, before any motion
            self.schedule = PolicySchedule(ckpt, self.mapping)
        else:
            self.schedule = PhaseSchedule(cfg.schedule, self.mapping)
        self.progress = progress
        self._source_input = getattr(self.schedule, "input", "gcev")  # what the base gain source reads
        self.arbiter = GainArbiter(cfg.gain_channel, self.mapping, c.period_s)
        self.gain_server: GainServer | None = None
        self.recorder: EpisodeRecorder | None = None
        self.episode_index = 0
        self.extra_meta: dict = {}
        self._operator_mark: bool | None = None
        import hashlib
        import json as _json

        from gac_runtime.config import to_dict

        self.config_hash = hashlib.sha256(_json.dumps(to_dict(cfg), sort_keys=True, default=str).encode()).hexdigest()[:16]
        self._stop_signal: int | None = None
        self._period_ns = int(round(cfg.loop.period_s * 1e9))
        self._robot_misses = 0
        self._ws_min = np.array(cfg.safety.workspace.min)
        self._ws_max = np.array(cfg.safety.workspace.max)

    # ------------------------------------------------------------------ gain channel, recording
    def open_gain_channel(self) -> GainServer | None:
        """Bind the gain channel (once; it serves every episode of this runtime)."""
        if self.gain_server is None and self.cfg.gain_channel.enabled:
            self.gain_server = GainServer(self.cfg.gain_channel, self.arbiter)
        return self.gain_server

    def close(self) -> None:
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

        import uuid

        # unique per episode, whatever runs in parallel: never overwrite a recording (the file opens with "xb")
        name = f"{self.task.name}_{time.strftime('%Y%m%d-%H%M%S')}_{os.getpid()}_{self.episode_index:05d}_{uuid.uuid4().hex[:8]}.gacrec"
        meta = {
            "task": self.task.name, "task_source": self.task.source, "law": self.law.name, "period_s": self.cfg.loop.period_s,
            "episode_index": self.episode_index, "config_hash": self.config_hash, "software_version": __version__,
            "mapping": self.mapping.to_dict(), "started_unix": time.time(), "link": self.cfg.link.kind,
            "gain_source": type(self.schedule).__name__, **self.extra_meta,
        }
        controller = getattr(self.robot, "controller", None)  # the in-process robot knows its start seed
        if controller is not None:
            meta.setdefault("seed", controller.seed)
            meta.setdefault("robot_episode", controller.episode)
        self.recorder = EpisodeRecorder(Path(rc.dir) / name, meta, rc.flush_s)
        self._operator_mark = None

    def _stop_recording(self, outcome: dict) -> None:
        if self.recorder is not None:
            self.recorder.close({**outcome, "operator_mark": self._operator_mark})
            self.recorder = None

    def _handle_controls(self, server: GainServer) -> None:
        for f in server.controls:
            if f & GP.GainFlags.MARK_SUCCESS:
                self._operator_mark = True
            if f & GP.GainFlags.MARK_FAILURE:
                self._operator_mark = False
            if f & GP.GainFlags.RECORD_START:
                self._start_recording()
            if f & GP.GainFlags.RECORD_STOP:
                self._stop_recording({"success": None, "stop_reason": "operator_stopped_recording"})

    # ------------------------------------------------------------------ signals
    def request_stop(self, signum: int = signal.SIGINT) -> None:
        self._stop_signal = signum

    @property
    def stop_signal(self) -> int | None:
        return self._stop_signal

    def _install_signals(self):
        old = {}
        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                old[s] = signal.signal(s, lambda signum, frame: self.request_stop(signum))
            except ValueError:  # not the main thread
                pass
        return old

    # ------------------------------------------------------------------ run
    def run(self) -> RunSummary:
        """One episode. A gain channel opened here is closed here (``run_episodes`` keeps one open)."""
        old_handlers = self._install_signals()
        gc_was_enabled = gc.isenabled()
        opened_here = self.gain_server is None
        try:
            return self._run()
        finally:
            if opened_here:
                self.close()
            for s, h in old_handlers.items():
                signal.signal(s, h)
            if gc_was_enabled:
                gc.enable()

    def _next_state(self, rate: Rate | None, timeout_s: float, last: RobotState) -> tuple[RobotState | None, int]:
        """The next status and the wake-up lateness (ns): on the local clock, or the robot's."""
        if rate is not None:
            return self.robot.read_state(0.0), 0
        due = last.received_ns + self._period_ns
        state = self.robot.read_state(timeout_s, due_ns=due, spin_s=self.cfg.loop.spin_s)
        if state is None:
            return None, 0
        if state.seq - last.seq > 1:  # a status came and went without an answer from us
            self._robot_misses += 1
        return state, max(0, state.received_ns - due)

    def warm_up(self) -> None:
        """One dry tick at home before connecting, so first-call costs (LAPACK, pinocchio) stay out of the loop."""
        q = np.array(self.desc.q_home)
        self.kin.update(q)
        g = self.kin.pose()
        T_e = self.ft.process(np.zeros(6), g[:3, :3])
        e_G = G.gcev(g, self.task.g_d, check=False)
        k = self.schedule.stiffness(e_G, 0.0)
        self.law.step(g, self.task.g_d, self.kin.jacobian_body(), T_e, k, self.mapping.damping(k))
        self.task.inserted(g)
        self.law.reset()
        self.schedule.reset()
        self.ft = FtProcessor(self.cfg.ft, self.kin.flange_T_tool, self.cfg.controller.period_s)

    def _run(self) -> RunSummary:
        cfg, robot, task = self.cfg, self.robot, self.task
        self.warm_up()
        dt = cfg.loop.period_s
        paced_by_robot = cfg.loop.pacing == "robot"
        wait_timeout = dt * cfg.loop.stale_ticks
        g_d = task.g_d
        max_ticks = int(np.ceil(task.cfg.time_limit_s / dt)) + int(np.ceil(cfg.ft.bias_duration_s / dt)) + 10
        stats = TickStats(max_ticks)
        self.law.reset()
        self.schedule.reset()
        self.arbiter.new_episode()
        server = self.open_gain_channel()

        try:
            state = robot.connect() if not robot.is_connected else robot.read_state(wait_timeout)
        except RobotError as e:
            return self._summary(False, "no_robot", str(e), None, stats, 0, 0.0)
        if state is None:
            return self._summary(False, "no_robot", "no status from the robot", None, stats, 0, 0.0)
        log.info("run_start", task=task.name, law=self.law.name, pacing=cfg.loop.pacing, period_s=dt, seq=state.seq)

        rate = None if paced_by_robot else Rate(dt, cfg.loop.spin_s)
        self._robot_misses = 0
        zero = np.zeros(robot.qdot_max.shape)
        bias_ticks = int(round(cfg.ft.bias_duration_s / dt))
        ticks = 0
        stale = 0
        stale_total = 0
        reason, message = "time_limit", f"time limit {task.cfg.time_limit_s:g} s reached"
        t_success = None
        inside_since = None
        peak_force = 0.0
        still_since = None
        last_p = None
        g = self.kin.forward(state.q)
        last_state = state
        every = max(1, int(round(cfg.loop.progress_s / dt)))
        control_ticks = 0
        t_control0 = 0.0
        wait_since: float | None = None
        if cfg.loop.disable_gc:
            gc.collect()
            gc.disable()
        if rate is not None:
            rate.start()
        late = 0
        try:
            while True:
                if self._stop_signal is not None:
                    reason = "signal"
                    message = f"stopped by signal {signal.Signals(self._stop_signal).name}"
                    break
                if ticks > 0:
                    state, robot_late = self._next_state(rate, wait_timeout, last_state)
                    if rate is None:
                        late = robot_late
                t0 = time.perf_counter_ns()  # compute is timed from the state in hand to the command sent
                if state is None:
                    stale += 1
                    stale_total += 1
                    if stale >= cfg.loop.stale_ticks or paced_by_robot:  # robot pacing waited stale_ticks already
                        robot.send_velocity(last_state.seq, zero)
                        n_stale = cfg.loop.stale_ticks if paced_by_robot else stale
                        reason = "stale_state"
                        message = (f"robot link lost: no new status for {n_stale} ticks ({n_stale * dt * 1e3:.0f} ms); "
                                   "commanded zero velocity")
                        break
                    ticks += 1
                    stats.add(time.perf_counter_ns() - t0, late)
                    if rate is not None:
                        late = rate.wait()
                    continue
                stale = 0
                last_state = state
                if state.bits.stopped:
                    reason, message = self._robot_stop_reason(state)
                    break

                self.kin.update(state.q)
                g = self.kin.pose()
                R = g[:3, :3]
                if server is not None:
                    now = time.monotonic()
                    server.poll(now)
                    if server.controls:
                        self._handle_controls(server)
                if ticks < bias_ticks:  # zero the F/T sensor at rest
                    self.ft.add_bias_sample(state.wrench, R)
                    robot.send_velocity(state.seq, zero)
                    if ticks == bias_ticks - 1:
                        bias = self.ft.finish_bias()
                        log.info("ft_bias_zeroed", samples=bias_ticks, bias=np.round(bias, 3).tolist())
                    ticks += 1
                    stats.add(time.perf_counter_ns() - t0, late)
                    if rate is not None:
                        late = rate.wait()
                    continue
                wait_s = cfg.gain_channel.wait_for_first_gain_s
                if control_ticks == 0 and wait_s is not None and server is not None and self.arbiter.gains_this_episode == 0:
                    # hold still until the gain source (an expert, a person's tuner) is talking to us;
                    # wall-clock time: in lockstep, simulated seconds pass far faster than a process starts
                    if wait_since is None:
                        wait_since = time.monotonic()
                    if time.monotonic() - wait_since > wait_s:
                        robot.send_velocity(state.seq, zero)
                        reason, message = "no_gain_source", f"no gain packet within {wait_s:g} s (gain_channel.wait_for_first_gain_s)"
                        break
                    robot.send_velocity(state.seq, zero)
                    if server.subscribers:
                        e_hold = G.gcev(g, g_d, check=False)
                        server.publish(time.monotonic(), lambda: self._telemetry(ticks, state, 0.0, e_hold, self.arbiter.safe_k, zero, zero))
                    ticks += 1
                    stats.add(time.perf_counter_ns() - t0, late)
                    if rate is not None:
                        late = rate.wait()
                    continue
                if control_ticks == 0:
                    t_control0 = ticks * dt
                    if cfg.record.auto:
                        self._start_recording()
                t = control_ticks * dt

                depth, lateral = task.insertion(g)
                if task.inside(depth, lateral):
                    if inside_since is None:
                        inside_since = t
                    if t - inside_since >= task.cfg.success.hold_s:
                        t_success = t
                        robot.send_velocity(state.seq, zero)
                        reason, message = "success", f"peg inserted {depth * 1e3:.1f} mm deep, {lateral * 1e3:.2f} mm off axis"
                        ticks += 1
                        control_ticks += 1
                        stats.add(time.perf_counter_ns() - t0, late)
                        break
                else:
                    inside_since = None

                T_e = self.ft.process(state.wrench, R)
                force = float(np.linalg.norm(T_e[:3]))
                peak_force = max(peak_force, force)
                e_G = G.gcev(g, g_d, check=False)
                s_in = e_G if self._source_input == "gcev" else G.cev(g, g_d, check=False)
                k, d = self.arbiter.step(self.schedule.stiffness(s_in, t), time.monotonic())
                J_b = self.kin.jacobian_body()
                out = self.law.step(g, g_d, J_b, T_e, k, d)
                qdot = out.qdot

                # safety: force and workspace stop; tool speed limit scales the command
                p = g[:3, 3]
                if force > cfg.safety.max_force_n:
                    robot.send_velocity(state.seq, zero)
                    reason, message = "force_limit", f"contact force {force:.1f} N over the limit {cfg.safety.max_force_n:g} N"
                    break
                if np.any(p < self._ws_min) or np.any(p > self._ws_max):
                    robot.send_velocity(state.seq, zero)
                    reason, message = "workspace", f"tool point {np.round(p, 3).tolist()} m left the workspace box"
                    break
                v_tool = float(np.linalg.norm(J_b[:3] @ qdot))  # |J_s[:3] qdot| = |R J_b[:3] qdot|: no second Jacobian
                if v_tool > cfg.safety.max_tool_speed_m_s:
                    s = cfg.safety.max_tool_speed_m_s / v_tool
                    qdot = qdot * s
                    self.law.V = self.law.V * s
                qdot = robot.send_velocity(state.seq, qdot)  # what was actually sent, after the robot's limits
                t_sent = time.perf_counter_ns()
                compute = t_sent - t0
                if rate is None and t_sent - state.received_ns > self._period_ns:
                    self._robot_misses += 1  # the answer left after the robot's next cycle began
                if self.recorder is not None:
                    self._record(t, ticks, state, e_G, g, k, d, qdot, T_e, out.scale)
                if server is not None and server.subscribers:
                    server.publish(time.monotonic(), lambda: self._telemetry(ticks, state, t, e_G, k, d, T_e))

                # bookkeeping: stuck / time limit
                if last_p is not None:
                    if np.linalg.norm(p - last_p) / dt < task.cfg.stuck.max_speed_m_s:
                        if still_since is None:
                            still_since = t
                        elif t - still_since >= task.cfg.stuck.duration_s:
                            reason, message = "stuck", f"tool still for {task.cfg.stuck.duration_s:g} s at depth {depth * 1e3:.1f} mm"
                            ticks += 1
                            control_ticks += 1
                            stats.add(compute, late)
                            break
                    else:
                        still_since = None
                last_p = p
                if self.progress is not None and control_ticks % every == 0:
                    self.progress(Progress(t, self.schedule.phase, depth, lateral, force, e_G))
                ticks += 1
                control_ticks += 1
                stats.add(compute, late)
                if t >= task.cfg.time_limit_s:
                    break
                if rate is not None:
                    late = rate.wait()
        finally:
            if cfg.loop.disable_gc:
                gc.enable()
            try:
                robot.stop()
            except Exception as e:  # noqa: BLE001 - the stop must not mask the outcome
                log.error("robot_stop_failed", error=str(e))
        summary = self._summary(
            reason == "success",
            reason,
            message,
            t_success,
            stats,
            ticks,
            ticks * dt,
            rate=rate,
            peak_force=peak_force,
            g=g,
            last_state=last_state,
            stale_total=stale_total,
        )
        self._stop_recording({"success": summary.success, "stop_reason": reason, "message": message,
                              "time_to_success_s": t_success, "peak_force_n": peak_force, "ticks": ticks})
        log.info("run_done", success=summary.success, stop_reason=reason, message=message, ticks=ticks,
                 deadline_misses=summary.deadline_misses, t_control0=t_control0)
        return summary

    def _record(self, t, tick, state: RobotState, e_G, g, k, d, qdot, T_e, scale) -> None:
        r = self.recorder.row()
        r["t"] = t
        r["tick"] = tick
        r["robot_seq"] = state.seq
        r["status"] = int(state.bits)
        r["source"] = GP.SOURCES.index(self.arbiter.source)
        r["phase"] = self.schedule.index
        r["flags"] = 1 if scale < 1.0 else 0
        r["e_G"] = e_G
        r["e_C"] = G.cev(g, self.task.g_d, check=False)
        r["kp"] = k[:3]
        r["kr"] = k[3:]
        r["kd"] = d
        r["action"] = self.mapping.action(k)
        r["q"] = state.q
        r["qdot"] = state.qdot
        r["qdot_cmd"] = qdot
        r["wrench_raw"] = state.wrench
        r["wrench"] = T_e
        r["g"] = g
        r["g_d"] = self.task.g_d
        self.recorder.commit()

    def _telemetry(self, tick, state: RobotState, t, e_G, k, d, T_e) -> GP.Telemetry:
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
        return GP.Telemetry(
            tick, state.seq, t, int(state.bits), a.source, a.last_seq, flags, tuple(e_G), tuple(k[:3]), tuple(k[3:]),
            tuple(d), tuple(a.req_k[:3]), tuple(a.req_k[3:]), tuple(T_e), dict(a.counters),
        )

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
                if s.stop_reason == "signal" or s.stop_reason in ("no_robot",):
                    break
                self.robot.disconnect()
        finally:
            self.close()
        return out

    @staticmethod
    def _robot_stop_reason(state: RobotState) -> tuple[str, str]:
        if state.bits & StatusBits.PROTECTIVE_STOP:
            return "robot_protective_stop", f"robot protective stop ({state.error.name})"
        if state.bits & StatusBits.WATCHDOG_STOP:
            return "robot_watchdog_stop", "robot watchdog stop: it saw no valid command for too long"
        return "robot_error", f"robot stopped with error {state.error.name}"

    def _summary(self, success, reason, message, t_success, stats: TickStats, ticks, duration, *, rate=None,
                 peak_force=0.0, g=None, last_state: RobotState | None = None, stale_total=0) -> RunSummary:
        timing = stats.summary()
        depth = lateral = float("nan")
        e_G = [float("nan")] * 6
        if g is not None:
            depth, lateral = self.task.insertion(g)
            e_G = G.gcev(g, self.task.g_d, check=False).tolist()
        return RunSummary(
            success=success,
            stop_reason=reason,
            message=message,
            task=self.task.name,
            law=self.law.name,
            ticks=ticks,
            duration_s=duration,
            time_to_success_s=t_success,
            deadline_misses=self._robot_misses if rate is None else rate.overruns,
            stale_ticks=stale_total,
            tick_compute_us=timing["tick_compute_us"],
            wake_late_us=timing["wake_late_us"],
            peak_force_n=peak_force,
            final_depth_m=depth,
            final_lateral_m=lateral,
            final_e_G=e_G,
            phase=self.schedule.phase,
            robot_cmd_missed=0 if last_state is None else last_state.cmd_missed,
            robot_cmd_stale=0 if last_state is None else last_state.cmd_stale,
            link=self.robot.counters(),
        )


def make_robot(cfg: RunConfig, task: Task) -> Robot:
    """The Robot the config asks for."""
    desc = get_robot(cfg.robot.model)
    qdot_max = np.array(desc.qdot_max) * cfg.controller.joint_speed_scale
    if cfg.link.kind == "udp":
        from gac_runtime.robots.udp import UdpRobot

        return UdpRobot(qdot_max, cfg.link.udp)
    from gac_runtime.robots.sim import SimRobot

    flange_T_tool = None if cfg.robot.tool is None else cfg.robot.tool.matrix()
    r = SimRobot(desc, cfg.link.sim, task, flange_T_tool)
    r.qdot_max = qdot_max
    return r
