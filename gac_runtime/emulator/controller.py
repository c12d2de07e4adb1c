"""The emulated robot controller: MuJoCo arm + peg + hole, servo, F/T sensor, watchdog and safety stops.

One ``cycle(command)`` advances the robot by one controller cycle. The UDP emulator process calls it on the
wall clock (realtime) or once per command (lockstep); ``SimRobot`` calls it in-process. Both therefore get
the same watchdog, protective stop, joint-limit stop and counters.

What a real controller does, and so this one:
- a command that answers the latest status is *valid*; one answering an older status is *stale* (counted,
  its velocity still applied, but it does not feed the watchdog); a cycle without any is *missed*;
- without a command the servo coasts at the last commanded velocity; after ``watchdog_cycles`` cycles
  without a valid command it decelerates to standstill and raises WATCHDOG_STOP;
- a contact force over ``force_limit_n`` is a protective stop; a joint outside its limits is an error stop;
- a stop latches until a new session (START).

Torque-driven (``actuation: torque``): commands are ``TorqueCommand``s, checked against the drive's torque and
torque-rate limits; a missed cycle holds the last torque; every stop, and an arm between sessions, is held by the
brake (gravity compensation plus a stiff, critically damped hold of the joints where the stop began).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from gac_runtime.common.errors import ConfigError, IKError
from gac_runtime.common.log import get_logger
from gac_runtime.common.timing import KERNELS_COMPILING, notice_if_slow
from gac_runtime.control.task import Task, sample_start_configuration
from gac_runtime.core import kernels as K
from gac_runtime.core.limits import scale_to_limits
from gac_runtime.core.statics import GRAVITY_WORLD, weight_load
from gac_runtime.emulator.config import EmulatorConfig, FtSensorConfig
from gac_runtime.emulator.physics import ArmPhysics, add_floor
from gac_runtime.emulator.scene import peg_in_hole_scene
from gac_runtime.core.limits import StreamCheck
from gac_runtime.model.description import RobotDescription
from gac_runtime.model.kinematics import Kinematics
from gac_runtime.transport.protocol import Command, CommandFlags, ErrorCode, Status, StatusBits, TorqueCommand

__all__ = ["EmulatedController", "EmulatorConfig", "FtSensorConfig", "Counters"]

log = get_logger(__name__)
_LAST = int(CommandFlags.LAST)
_NO_STATE = np.zeros(0)  # scale_into_limits scales a law's state with the command: the servo has none


@dataclass
class Counters:
    """What the controller counted; logged when the emulator exits."""

    sessions: int = 0
    cycles: int = 0
    commands_valid: int = 0
    commands_stale: int = 0
    commands_stale_dropped: int = 0  # stale and older than the command applied: not applied
    commands_future: int = 0  # answered a status not sent yet: ignored
    cycles_missed: int = 0
    speed_clamped: int = 0
    watchdog_stops: int = 0
    protective_stops: int = 0
    error_stops: int = 0
    limit_violations: int = 0  # valid commands whose velocity or acceleration (torque or its rate) broke the limits
    jerk_violations: int = 0  # valid commands within those whose jerk broke its limit: counted, never refused
    peak_force_n: float = 0.0
    peak_accel_ratio: float = 0.0  # the largest commanded |acceleration| / limit of any axis
    peak_jerk_ratio: float = 0.0
    peak_applied_accel_ratio: float = 0.0  # the largest step of the servo's velocity in a cycle / what the limit allows
    peak_requested_step_ratio: float = 0.0  # the largest step the commands asked of it (late or stale ones included)
    peak_penetration_m: float = 0.0  # the deepest the peg sank into the hole's geometry (sampled once a cycle), m

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def physics_step(cfg: EmulatorConfig, task: Task | None) -> float:
    """The emulator's physics step: its own, or the shorter one a task's contact is meant for (``hole.contact.
    physics_step_s``); the cycle must be a whole multiple of it, and the contact's time constant at least two of it."""
    step = cfg.physics_timestep_s
    if task is None:
        return step
    contact = task.hole_geometry.contact
    if contact.physics_step_s is not None and contact.physics_step_s < step:
        step = contact.physics_step_s
        ratio = cfg.cycle_s / step
        if abs(ratio - round(ratio)) > 1e-9:
            raise ConfigError(task.source, "hole.contact.physics_step_s", f"{step:g} s does not divide the emulator's "
                              f"cycle ({cfg.cycle_s:g} s): give a step the cycle is a whole multiple of")
    if contact.solref[0] < 2.0 * step - 1e-12:
        raise ConfigError(task.source, "hole.contact.solref", f"time constant {contact.solref[0]:g} s is "
                          f"below 2 physics steps ({2.0 * step:g} s): raise it or lower physics_timestep_s")
    return step


class EmulatedController:
    """The controller of one emulated arm (state machine + physics)."""

    def __init__(
        self,
        robot: RobotDescription,
        cfg: EmulatorConfig = EmulatorConfig(),
        task: Task | None = None,
        *,
        seed: int = 0,
        flange_T_tool=None,
    ):
        self.robot = robot
        self.cfg = cfg
        self.task = task
        self.seed = seed
        self.physics_step_s = physics_step(cfg, task)
        scene = peg_in_hole_scene(task.hole_pose, task.hole_geometry) if task is not None else add_floor
        self.torque_drive = tq = cfg.torque.for_robot(robot)
        self.physics = ArmPhysics(robot, flange_T_tool, timestep=self.physics_step_s, scene=scene,
                                  actuation=cfg.actuation, torque=tq)
        self.torque_driven = cfg.actuation == "torque"
        self._M_full = np.zeros((self.physics.model.nv, self.physics.model.nv))  # the brake's mass matrix, dense
        self._tau_max = np.array(tq.tau_max) * (1.0 + 1e-6)
        self._tau_step_max = np.array(tq.tau_rate_max) * cfg.cycle_s * (1.0 + 1e-6)
        self.kin = Kinematics(robot, flange_T_tool)
        self.q_min, self.q_max, self.qdot_max = robot.limits()
        self._ft_rng = np.random.default_rng(seed + 7919)
        self._bias = np.asarray(cfg.ft.bias, dtype=float)
        self._noise = np.r_[[cfg.ft.noise_force_n] * 3, [cfg.ft.noise_torque_nm] * 3]
        self._noisy = bool(np.any(self._noise))
        # mass below the sensor, for the true contact force behind the protective stop
        self._mg_world = float(self.physics.model.body_subtreemass[self.physics.tool_body]) * np.array(GRAVITY_WORLD)
        # a robot that compensates gravity in torque mode (an FR3) does so for its links, the end effector it was
        # configured with (the sensor and the peg below it, as an integrator enters them in Franka's Desk) and an extra
        # load a client sets (FCI's SetLoad: kg, centre of mass in the flange frame)
        self.extra_load: tuple[float, np.ndarray] = (0.0, np.zeros(3))
        self._load_jac = np.zeros((3, self.physics.model.nv))
        self.counters = Counters()
        self.stream_check = StreamCheck(robot.joint_limits(), cfg.cycle_s)
        with notice_if_slow(2.0, lambda: log.info("kernels_compiling", note=KERNELS_COMPILING)):
            K.compile_all()  # the command checks' kernels, compiled (or loaded) before any client is served
        self._accel_max = np.array(robot.qddot_max) * (1.0 + 1e-6)
        self._room = self._accel_max * cfg.cycle_s  # the largest velocity step the servo takes in a cycle
        self._kernels = K.AVAILABLE  # the servo and the safety checks compiled; False: their numpy reference lines
        self.refuse_beyond_limits = cfg.refuse_beyond_limits  # a front end with its own check (Stream Motion) turns it off
        self.check_commands = True
        self.episode = -1
        self.active = False
        self._reset_session_state()
        # warm up: the first physics steps pay one-time costs; pay them before any session
        self.physics.step(self.brake_torque() if self.torque_driven else np.zeros(robot.dof), cfg.cycle_s)
        self.status()
        self.physics.reset(robot.q_home)

    # ------------------------------------------------------------------ sessions
    def _reset_session_state(self) -> None:
        self.seq = 0
        self.cycle_index = 0
        self.bits = StatusBits(0)
        self.error = ErrorCode.NONE
        self.qdot_cmd = np.zeros(self.robot.dof)
        self.tau_cmd: np.ndarray | None = None  # torque-driven: the torque commanded (None: the brake holds)
        self._tau_applied = None
        self._q_brake = None
        self._applied = np.zeros(self.robot.dof)
        self._applied_prev = np.zeros(self.robot.dof)
        self.consecutive_missing = 0
        self.session_missed = 0
        self.session_stale = 0
        self.session_peak_penetration_m = 0.0
        self._stopping = False
        self._end_after_stop = False
        self.last_valid_cycle = -1
        self._last_checked_cycle = -1
        self._applied_seq = -1  # the seq of the command the servo follows
        self._standstill_logged = True
        self.watchdog_armed = True
        self.alarm_detail: str | None = None

    def start_session(self, q0=None, *, arm_watchdog_on_first_command: bool = False) -> Status:
        """A client sent START: reset to a start pose (sampled from the task, seeded), clear faults.

        ``arm_watchdog_on_first_command``: the watchdog waits for the stream's first command (Stream Motion: a
        client may read a few statuses before it commands), else it runs from the first cycle.
        """
        self.episode += 1
        self.counters.sessions += 1
        self._reset_session_state()
        self.watchdog_armed = not arm_watchdog_on_first_command
        if q0 is None:
            q0 = self._sample_start_configuration()
        self.physics.reset(q0)
        self.stream_check.reset()
        self.active = True
        self.bits = StatusBits.READY
        log.info("emulator_session_start", episode=self.episode, q0_deg=np.rad2deg(q0).round(2).tolist())
        return self.status()

    def _sample_start_configuration(self) -> np.ndarray:
        q_home = np.array(self.robot.q_home)
        if self.cfg.reset == "move":  # a real arm: it stays where the last session left it (home at first)
            return q_home if self.episode == 0 else self.physics.q
        if self.task is None:
            return q_home
        try:
            return sample_start_configuration(self.kin, self.task, np.random.default_rng(self.start_entropy()), q_home)
        except IKError as e:
            log.warning("emulator_start_unreachable", task=self.task.name, episode=self.episode, error=str(e))
            return self.kin.inverse(self.task.g_d, q_home)

    def start_entropy(self) -> list[int]:
        """What seeds episode i's start pose: (seed, i) for training data, (seed, i, 1) for tests (evaluation).

        The two streams never meet, whatever seeds a collection and an evaluation are given.
        """
        return [self.seed, self.episode] if self.cfg.seed_stream == "train" else [self.seed, self.episode, 1]

    def end_session(self) -> None:
        """STOP received (or the last command applied): stop streaming, hold still."""
        if self.active:
            log.info("emulator_session_end", episode=self.episode, cycles=self.cycle_index, missed=self.session_missed,
                     stale=self.session_stale, peak_penetration_mm=round(self.session_peak_penetration_m * 1e3, 4))
        self.active = False
        self.bits &= ~StatusBits.READY
        self.qdot_cmd[:] = 0.0
        self.tau_cmd = None  # the brake holds the arm

    # ------------------------------------------------------------------ the torque drive
    def brake_torque(self) -> np.ndarray:
        """Hold the joints where the brake engaged: gravity (and Coriolis) compensated, a critically damped hold of
        ``torque.brake_hz`` on each joint's own inertia, within the drive's torques."""
        ph, m = self.physics, self.physics.model
        q, qdot = ph.q, ph.qdot
        if self._q_brake is None:
            self._q_brake = q
        mujoco.mj_fullM(m, ph.data, self._M_full)
        inertia = np.diag(self._M_full)[ph.dof_adr]  # the mass matrix's diagonal, armature included
        w = 2.0 * math.pi * self.cfg.torque.brake_hz
        bias = ph.data.qfrc_bias[ph.dof_adr]
        if self.robot.torque.gravity_compensated:  # the robot's own compensation already holds the weight
            bias = bias - ph.data.qfrc_gravcomp[ph.dof_adr]
        tau = bias + inertia * (w * w * (self._q_brake - q) - 2.0 * w * qdot)
        return np.clip(tau, -self._tau_max, self._tau_max)

    def _execute_torque(self) -> None:
        """This cycle's torque: the command (held through missed cycles), else the brake."""
        if self._stopping or self.tau_cmd is None or not self.active:
            tau = self.brake_torque()
        else:
            self._q_brake = None
            tau = self.tau_cmd
        self._tau_applied = tau
        if self.robot.torque.gravity_compensated:
            tau = tau + self._load_gravity()
        self.physics.step(tau, self.cfg.cycle_s)

    def _load_gravity(self) -> np.ndarray:
        """The joint torques that hold the tool (the body below the sensor) and the extra load against gravity."""
        ph, m, d = self.physics, self.physics.model, self.physics.data
        tau = np.zeros(self.robot.dof)
        body = ph.tool_body
        loads = [(float(m.body_mass[body]), d.xipos[body])]
        mass, com = self.extra_load
        if mass > 0.0:
            g_F = ph.site_pose(ph.flange_site)
            loads.append((mass, g_F[:3, :3] @ com + g_F[:3, 3]))
        for mass, point in loads:
            mujoco.mj_jac(m, d, self._load_jac, None, np.asarray(point, dtype=float), body)
            tau -= self._load_jac[:, ph.dof_adr].T @ (mass * np.asarray(GRAVITY_WORLD))
        return tau

    def _check(self, command: Command | TorqueCommand) -> bool:
        """The command against the drive's limits before it is applied (False: refused, the arm stops); a front end
        that checks its protocol's own way (FCI's reflexes) sets ``check_commands`` False."""
        if not self.check_commands:
            return True
        return self._check_torque(command) if self.torque_driven else self._check_stream(command.qdot)

    def _check_torque(self, command: TorqueCommand) -> bool:
        """Torque and torque rate of the command against the drive's limits (from the torque applied last)."""
        tau = np.asarray(command.tau, dtype=float)
        broke = None
        if self._kernels and tau.shape == self._tau_max.shape:  # within every limit, decided compiled; a broken one is
            has = self._tau_applied is not None  # named by the lines below
            if K.torque_within(np.ascontiguousarray(tau), self._tau_max, self._tau_applied if has else tau, has,
                               self._tau_step_max):
                return True
        if tau.shape != self._tau_max.shape or not np.isfinite(tau).all():
            broke = f"torque command of shape {tau.shape} or not finite"
        elif (np.abs(tau) > self._tau_max).any():
            j = int(np.argmax(np.abs(tau) / self._tau_max))
            broke = f"joint {j + 1} torque {tau[j]:.1f} N m beyond {self._tau_max[j]:.0f}"
        elif self._tau_applied is not None and (np.abs(tau - self._tau_applied) > self._tau_step_max).any():
            j = int(np.argmax(np.abs(tau - self._tau_applied) / self._tau_step_max))
            broke = (f"joint {j + 1} torque step {tau[j] - self._tau_applied[j]:+.2f} N m in a cycle beyond "
                     f"{self._tau_step_max[j]:.2f} (torque rate limit)")
        if broke is None:
            return True
        self.counters.limit_violations += 1
        if self.counters.limit_violations <= 3:
            log.warning("emulator_command_beyond_limits", episode=self.episode, cycle=self.cycle_index, detail=broke)
        if self.refuse_beyond_limits or "shape" in broke:
            self.alarm(f"command beyond the limits: {broke}")
            return False
        return True

    # ------------------------------------------------------------------ one cycle
    def cycle(self, command: Command | TorqueCommand | None) -> Status:
        """Take this cycle's command (None: none arrived), advance one cycle, return the new status."""
        self._run_cycle(command)
        return self.status()

    def advance(self, command: Command | TorqueCommand | None) -> None:
        """``cycle`` without the ``Status`` built: for a front end that encodes its own state (FCI, RTDE, J519) or reads
        the arm in process (``SimRobot``). The cycle's reading is taken all the same (``sense``)."""
        self._run_cycle(command)
        self.sense()

    def _run_cycle(self, command: Command | TorqueCommand | None) -> None:
        cmd_received = False
        if command is not None and isinstance(command, TorqueCommand) != self.torque_driven:
            self.alarm(f"a {'velocity' if self.torque_driven else 'torque'} command to a "
                       f"{'torque' if self.torque_driven else 'velocity'}-driven arm")
            command = None
        if command is not None:
            if command.seq == self.seq:
                ok = self._check(command)
                self.watchdog_armed = True
                self.counters.commands_valid += 1
                self.last_valid_cycle = self.cycle_index
                self.consecutive_missing = 0
                cmd_received = ok
                if ok:
                    self._apply(command)
            elif command.seq < self.seq:
                self.counters.commands_stale += 1
                self.session_stale += 1
                self.consecutive_missing += 1
                if command.seq > self._applied_seq:  # newer than what the servo follows: applied, so checked as a valid one
                    if self._check(command):
                        self._apply(command)
                else:  # older than it (a reordered datagram): stepping back would be a jump
                    self.counters.commands_stale_dropped += 1
            else:
                self.counters.commands_future += 1
                self.consecutive_missing += 1
        else:
            self.counters.cycles_missed += 1
            self.session_missed += 1
            self.consecutive_missing += 1

        if not self._stopping and self.watchdog_armed and self.consecutive_missing >= self.cfg.watchdog_cycles:
            self._enter_stop(StatusBits.WATCHDOG_STOP, ErrorCode.WATCHDOG, "emulator_watchdog_stop")
            self.counters.watchdog_stops += 1

        if self.torque_driven:
            self._execute_torque()
        else:
            self._execute_velocity()
        pen = self.physics.penetration()
        if pen > self.session_peak_penetration_m:
            self.session_peak_penetration_m = pen
            self.counters.peak_penetration_m = max(self.counters.peak_penetration_m, pen)
        self.cycle_index += 1
        self.counters.cycles += 1
        self.seq = (self.seq + 1) & 0xFFFFFFFF
        self._check_safety()
        self.bits = self.bits.with_bit(StatusBits.COMMAND_RECEIVED, cmd_received)
        if self.bits.stopped and not self._standstill_logged and float(np.abs(self.physics.qdot).max()) < 1e-3:
            self._standstill_logged = True
            log.info("emulator_standstill", episode=self.episode, cycle=self.cycle_index, reason=self.error.name)
        if self._end_after_stop and self._at_rest():
            self.end_session()

    def _at_rest(self) -> bool:
        """The arm stands: its joints below 1e-3 rad/s (torque-driven), the servo's command zero (velocity)."""
        return float(np.abs(self.physics.qdot_view).max()) < 1e-3 if self.torque_driven else not self.qdot_cmd.any()

    def stopped_at_rest(self) -> bool:
        """A stop (commanded, protective, an alarm, the watchdog) latched and the arm at rest: nothing more will move."""
        return self.bits.stopped and self._at_rest()

    def _execute_velocity(self) -> None:
        """This cycle's velocity servo: a stop decelerates, and no cycle steps the velocity beyond the limits."""
        if self._stopping:  # a controlled stop, never harder than the arm's own acceleration limits
            dv = np.minimum(self.cfg.stop_decel_rad_s2, self._accel_max) * self.cfg.cycle_s
            mag = np.abs(self.qdot_cmd)
            self.qdot_cmd = np.sign(self.qdot_cmd) * np.maximum(mag - dv, 0.0)

        # what the servo executes: like a drive, it never steps its velocity by more than the acceleration limit allows
        # in a cycle, whatever order late and stale commands arrive in (the requested step is counted, not executed)
        if self._kernels:  # the same, compiled (tests/test_fast_path.py holds it to the lines below)
            req, app = K.servo_step(self.qdot_cmd, self._applied, self._applied_prev, self._room)
        else:
            room = self._room
            want = self.qdot_cmd - self._applied
            req = float((np.abs(want) / room).max())
            self._applied = self._applied + np.clip(want, -room, room)
            app = float((np.abs(self._applied - self._applied_prev) / room).max())
            self._applied_prev = self._applied.copy()
        c = self.counters
        c.peak_requested_step_ratio = max(c.peak_requested_step_ratio, req)
        c.peak_applied_accel_ratio = max(c.peak_applied_accel_ratio, app)
        self.physics.step(self._applied, self.cfg.cycle_s)

    def reference_velocity(self, qdot: np.ndarray) -> None:
        """A velocity the controller's own reference asks of the servo in a cycle without a command (J519 coasting)."""
        if not self._stopping:
            self._check_stream(qdot)
            self.qdot_cmd = np.asarray(qdot, dtype=float)

    def _check_stream(self, qdot) -> bool:
        """Velocity, acceleration and jerk of the command stream (from the commands, with their cycle spacing).

        False: the command is refused (it implied an acceleration beyond the limits) and the robot stops.
        """
        if self._stopping:
            return True
        gap = 1 if self._last_checked_cycle < 0 else self.cycle_index - self._last_checked_cycle
        self._last_checked_cycle = self.cycle_index
        broke = self.stream_check.feed(qdot, gap)
        pk = self.stream_check.peaks  # velocity, acceleration, jerk
        self.counters.peak_accel_ratio = float(pk[1])
        self.counters.peak_jerk_ratio = float(pk[2])
        if broke is not None:
            jerk = "jerk" in broke  # (velocity and acceleration are judged first: only jerk broke)
            if jerk:
                self.counters.jerk_violations += 1
            else:
                self.counters.limit_violations += 1
            if self.counters.limit_violations + self.counters.jerk_violations <= 3:
                log.warning("emulator_command_beyond_limits", episode=self.episode, cycle=self.cycle_index, detail=broke)
            if self.refuse_beyond_limits and not jerk:
                # as a real controller alarms: a command implying a step in velocity is refused, the arm stops
                self.alarm(f"command beyond the limits: {broke}")
                return False
        return True

    def _apply(self, command: Command | TorqueCommand) -> None:
        if self._stopping:
            return  # a stop latches: commands are ignored until a new session
        self._applied_seq = command.seq
        if self.torque_driven:
            tau = np.array(command.tau, dtype=float)  # np.clip's arithmetic without its Python wrapper
            self.tau_cmd = np.minimum(np.maximum(tau, -self._tau_max, out=tau), self._tau_max, out=tau)
            if int(command.flags) & _LAST:  # the last command: the brake takes the arm
                self._stopping = True
                self._end_after_stop = True
            return
        qdot = np.array(command.qdot, dtype=float)
        if K.AVAILABLE and qdot.shape == self.qdot_max.shape:
            scale = K.scale_into_limits(qdot, self.qdot_max, _NO_STATE)  # scale_to_limits, in place
        else:
            qdot, scale = scale_to_limits(qdot, self.qdot_max)
        if scale < 1.0:
            self.counters.speed_clamped += 1
        self.qdot_cmd = qdot
        if int(command.flags) & _LAST:
            self._stopping = True
            self._end_after_stop = True

    def alarm(self, detail: str) -> None:
        """A controller alarm (e.g. a command beyond the limits): a controlled stop that latches until a new session."""
        if self.alarm_detail is None:
            self.alarm_detail = detail
            self.counters.error_stops += 1
            self._enter_stop(StatusBits.ERROR, ErrorCode.COMMAND_LIMIT, "emulator_alarm_stop", detail=detail)

    def session_expired(self) -> bool:
        """A stopped session whose client has sent no valid command for ``session_expiry_s``: it may be ended."""
        if not (self.active and self.bits.stopped):
            return False
        since = self.cycle_index - max(self.last_valid_cycle, 0)
        return since * self.cfg.cycle_s > self.cfg.session_expiry_s

    def servo_reference(self) -> np.ndarray:
        """The joints' position reference (the integral of the applied velocity commands), rad."""
        return self.physics.data.act[: self.robot.dof].copy()

    def _enter_stop(self, bit: StatusBits, error: ErrorCode, event: str, **fields) -> None:
        self._stopping = True
        self._q_brake = None  # torque-driven: the brake holds where the stop began
        self._standstill_logged = False
        self.bits |= bit
        self.error = error
        log.warning(event, episode=self.episode, cycle=self.cycle_index, last_valid_cycle=self.last_valid_cycle, **fields)

    def _check_safety(self) -> None:
        if self._stopping and self.bits.stopped:
            return
        ph = self.physics
        q = ph.q_view
        if self._kernels:  # the lines below and contact_force, compiled (tests/test_fast_path.py)
            j, force = K.emulator_safety(q, self.q_min, self.q_max, ph.ft_force(), ph._ft_xmat, self._mg_world)
        else:
            out = (q < self.q_min) | (q > self.q_max)
            j = int(np.argmax(out)) if out.any() else -1
            force = None
        if j >= 0:  # a joint beyond its limits
            self._enter_stop(StatusBits.ERROR, ErrorCode.JOINT_LIMIT, "emulator_joint_limit_stop", joint=j + 1, q_deg=float(np.rad2deg(q[j])))
            self.counters.error_stops += 1
            return
        if force is None:
            force = self.contact_force()
        self.counters.peak_force_n = max(self.counters.peak_force_n, force)
        if force > self.cfg.force_limit_n:
            self._enter_stop(StatusBits.PROTECTIVE_STOP, ErrorCode.FORCE_LIMIT, "emulator_protective_stop", force_n=force)
            self.counters.protective_stops += 1

    # ------------------------------------------------------------------ readings
    def true_load(self) -> np.ndarray:
        """Noise-free load of the tool side on the sensor, sensor frame (MuJoCo reports the opposite)."""
        return -self.physics.ft_reading()

    def contact_wrench(self) -> np.ndarray:
        """True external (contact) wrench on the tool, at the sensor origin, sensor frame: load minus weight."""
        ph = self.physics
        g_s = ph.site_pose(ph.ft_site)
        R_s = g_s[:3, :3]
        c_s = R_s.T @ (ph.data.subtree_com[ph.tool_body] - g_s[:3, 3])
        return self.true_load() - weight_load(R_s, self._mg_world, c_s)

    def contact_force(self) -> float:
        """|contact force| at the sensor: the force part of ``contact_wrench``, load minus weight R_s^T m g (no lever)."""
        ph = self.physics
        F = -ph.ft_force() - ph.data.site_xmat[ph.ft_site].reshape(3, 3).T @ self._mg_world
        return math.sqrt(float(F @ F))

    def sense(self) -> list[float]:
        """Take this moment's reading: the motion bits, and the F/T sensor's (``last_wrench``, its noise drawn); the
        joint velocities, as a list."""
        ph = self.physics
        qdot = ph.qdot_view.tolist()
        self.bits = self.bits.with_bit(StatusBits.IN_MOTION, max(map(abs, qdot)) > 1e-3).with_bit(
            StatusBits.TORQUE_DRIVEN, self.torque_driven)
        wrench = self._bias - ph.ft_reading_view()  # the true load (the sensor reports the opposite), biased
        if self._noisy:
            wrench = wrench + self._ft_rng.normal(size=6) * self._noise
        self.last_wrench = wrench  # what the sensor read this cycle (also streamed as a Net F/T box)
        return qdot

    @property
    def time_us(self) -> int:
        """The robot's clock, microseconds since the session started."""
        return int(round(self.cycle_index * self.cfg.cycle_s * 1e6))

    def status(self) -> Status:
        """A new reading (``sense``) as this protocol's STATUS."""
        return self._status(self.sense())

    def _status(self, qdot: list[float]) -> Status:
        return Status(
            seq=self.seq,
            time_us=self.time_us,
            bits=self.bits,
            error=self.error,
            cmd_missed=self.session_missed,
            cmd_stale=self.session_stale,
            q=tuple(self.physics.q_view.tolist()),
            qdot=tuple(qdot),
            wrench=tuple(self.last_wrench.tolist()),
        )
