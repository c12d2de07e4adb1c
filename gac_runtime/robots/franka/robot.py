"""``FrankaRobot``: an FR3 over FCI, through Franka's own library (pylibfranka), behind the same ``Robot`` interface.

One connection (libfranka's ``Robot``) a stream: connect is FCI's Connect, a pre-flight on the robot's first state
(its mode, its errors), the collision behaviour, joint impedance and load from the settings, then the stream the law
needs: ``start_torque_control`` (GIC, CIC: ``tau_J_d``, the robot adds gravity) or ``start_joint_velocity_control``
over the joint impedance (GAC, CAC). Each tick reads the newest state with ``readOnce`` and answers it with
``writeOnce``, every command through the shared limiters first; the last command carries ``motion_finished``. A
reflex (libfranka's ``ControlException``) becomes a stopped state that names it, so the loop ends in a named fault.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from gac_runtime.common.errors import PreflightError, RobotError
from gac_runtime.common.log import get_logger
from gac_runtime.core.limits import StreamCheck, TorqueLimiter
from gac_runtime.core.statics import GRAVITY_WORLD, weight_load
from gac_runtime.model.description import RobotDescription
from gac_runtime.model.state import RobotState, RobotStatus, StopCause, WrenchSource
from gac_runtime.robots.base import Robot
from gac_runtime.robots.franka.config import FrankaConfig

log = get_logger(__name__)

PERIOD_S = 0.001  # FCI's cycle
_COLLISION = {"joint_reflex", "cartesian_reflex", "self_collision_avoidance_violation", "power_limit_violation"}
_COMMUNICATION = {"communication_constraints_violation"}
_LIMITS = {"joint_position_limits_violation", "cartesian_position_limits_violation"}


def _franka():
    try:
        import pylibfranka
    except ImportError:
        raise RobotError("--link franka needs Franka's own library: pip install 'gac_runtime[franka]' "
                         "(pylibfranka 0.21.3, research interface 10)") from None
    return pylibfranka


def realtime_kernel() -> bool:
    """A PREEMPT_RT kernel says so in /sys/kernel/realtime."""
    try:
        return Path("/sys/kernel/realtime").read_text().strip() == "1"
    except OSError:
        return False


def error_names(errors) -> list[str]:
    """libfranka's Errors as the names it prints ('["a", "b"]' -> ['a', 'b'])."""
    text = str(errors).strip()
    return [n.strip().strip('"') for n in text.strip("[]").split(",") if n.strip()]


def stop_cause(names: list[str]) -> StopCause:
    if not names:
        return StopCause.NONE
    if _COMMUNICATION & set(names):
        return StopCause.WATCHDOG
    if _COLLISION & set(names):
        return StopCause.PROTECTIVE
    if _LIMITS & set(names):
        return StopCause.JOINT_LIMIT
    return StopCause.ERROR


class FrankaRobot(Robot):
    actuations = ("torque", "velocity")

    def __init__(self, cfg: FrankaConfig, robot: RobotDescription, joint_speed_scale: float = 1.0,
                 period_s: float = PERIOD_S, actuation: str = "torque", ft_source: str = "robot"):
        super().__init__(limits=robot.joint_limits(joint_speed_scale), dt=period_s)
        self.cfg, self.desc = cfg, robot
        self.torque_limiter = TorqueLimiter(robot.torque.tau_max, robot.torque.tau_rate_max, period_s)
        self.mode = actuation
        self.ft_source = ft_source
        self.collision_force_n = float(min(cfg.collision_force[:3]))  # SetCollisionBehavior's, at every connect
        self._fr = None  # the pylibfranka module, imported at connect
        self._robot = None  # pylibfranka.Robot: one connection a stream
        self._ctl = None  # its ActiveControl once the motion started
        self._finished = False
        self._reflex: list[str] = []
        self._mg = np.array(GRAVITY_WORLD) * robot.tool_mass  # the tool's weight below the sensor, for --ft robot
        self._com = np.array(robot.tool_com_ft)
        self._flange_T_ft = np.array(robot.flange_T_ft)
        self.counts = {"states": 0, "commands": 0, "reflexes": 0, "gaps": 0}
        # a dry run: the stream it would have sent, against the FR3's limits (1 = the limit)
        self.dry = StreamCheck(robot.joint_limits(1.0), period_s)
        self._dry_tau = np.zeros(robot.dof)
        self._dry_peaks = {"torque": 0.0, "torque_rate": 0.0}
        self._last_id = None
        self._arrived_ns = 0

    @property
    def is_connected(self) -> bool:
        return self._robot is not None

    def use_torque(self) -> None:
        if self.mode != "torque":
            raise RobotError("this Franka stream was started for joint velocities: build the link for a torque law")

    # ------------------------------------------------------------------ connect
    def connect(self, timeout_s: float | None = None) -> RobotState:
        fr = self._fr = _franka()  # the module, once: the tick's commands and reads use it
        if abs((self.dt or 0.0) - PERIOD_S) > 1e-9:
            raise PreflightError(f"FCI cycles every 1 ms; controller.period_s is {self.dt:g} s (set --period 0.001)")
        host = self.cfg.robot_host
        rt = self.cfg.realtime
        if rt == "auto":
            rt = "enforce" if realtime_kernel() else "ignore"
            if rt == "ignore":
                log.warning("franka_realtime_ignored", reason="no PREEMPT_RT kernel (/sys/kernel/realtime): libfranka "
                            "runs with RealtimeConfig.kIgnore, its loop on SCHED_FIFO where permitted")
        config = fr.RealtimeConfig.kEnforce if rt == "enforce" else fr.RealtimeConfig.kIgnore
        end = time.monotonic() + (self.cfg.connect_timeout_s if timeout_s is None else timeout_s)
        while True:  # a robot not listening yet (booting, an emulator starting) is asked again until the timeout
            try:
                self._robot = fr.Robot(host, config)
                break
            except fr.RealtimeException as e:
                raise PreflightError(f"libfranka refused the real-time setting: {e} (link.franka.realtime: ignore runs "
                                     "without a PREEMPT_RT kernel)") from None
            except RuntimeError as e:  # libfranka's exceptions are RuntimeErrors: a version mismatch, or no robot there
                if "version" in str(e).lower():
                    raise PreflightError(f"the robot at {host} speaks another FCI version: {e} (pylibfranka 0.21.3 "
                                         "speaks 10: a robot system 5.9 or later, or the pylibfranka that matches it)") \
                        from None
                if time.monotonic() >= end:
                    raise RobotError(f"no FCI at {host}: {e} (is the robot on with FCI enabled in Desk, or the emulator "
                                     f"running on {host}?)") from None
                time.sleep(0.1)
        try:
            self._preflight(fr)
            if not self.cfg.dry_run:  # a dry run starts no motion: the robot stands, its states stream
                self._ctl = self._robot.start_torque_control() if self.mode == "torque" else \
                    self._robot.start_joint_velocity_control(fr.ControllerMode.JointImpedance)
        except PreflightError:
            self.disconnect()
            raise
        except RuntimeError as e:  # CommandException (refused), ControlException (aborted), NetworkException
            self.disconnect()
            raise PreflightError(f"the robot at {host} did not start the motion: {e}") from None
        self._finished = False
        self._reflex = []
        self._start_stream()
        log.info("franka_connected", host=host, mode=self.mode, realtime=rt)
        state = self._read_state(0.0, None, 0.0)
        if state is None:
            self.disconnect()
            raise RobotError(f"no state from the robot at {host} after the motion started")
        return self._deliver(state)

    def _preflight(self, fr) -> None:
        """The robot's first state: not in reflex (or recovered once, link.franka.recover), not user-stopped; then
        its collision behaviour, joint impedance and load from the settings."""
        s = self._robot.read_once()
        mode = str(s.robot_mode)
        if mode.endswith("UserStopped"):
            raise PreflightError("the robot's user stop is pressed: release it (Desk shows the robot white)")
        if mode.endswith("Reflex"):
            names = error_names(s.current_errors) or error_names(s.last_motion_errors)
            if not self.cfg.recover:
                raise PreflightError(f"the robot is in reflex ({', '.join(names) or 'no error named'}): clear it with "
                                     "AutomaticErrorRecovery (link.franka.recover: true) or in Desk")
            log.warning("franka_recovering", errors=names)
            self._robot.automatic_error_recovery()
            for _ in range(100):  # a state already on its way still shows the reflex
                s = self._robot.read_once()
                if not str(s.robot_mode).endswith("Reflex"):
                    break
            else:
                raise PreflightError(f"the robot stayed in reflex after AutomaticErrorRecovery ({', '.join(names)}): "
                                     "clear it in Desk")
        c = self.cfg
        self._robot.set_collision_behavior(list(c.collision_torque_nm), list(c.collision_torque_nm),
                                           list(c.collision_force), list(c.collision_force))
        self._robot.set_joint_impedance(list(c.joint_impedance))
        self._robot.set_load(c.load_kg, list(c.load_com_m), [0.0] * 9)  # a point mass
        # the EE frame at the F/T sensor's measuring frame, K at EE: K_F_ext_hat_K is the wrench a sensor there reads
        self._robot.set_EE(list(self._flange_T_ft.T.reshape(16)))
        self._robot.set_K(list(np.eye(4).reshape(16)))

    # ------------------------------------------------------------------ states
    def _read_state(self, timeout_s: float, due_ns: int | None, spin_s: float) -> RobotState | None:
        if self._ctl is None:
            return self._idle_state()
        fr = self._fr
        try:
            s, _ = self._ctl.readOnce()
        except fr.ControlException as e:  # a reflex: the motion is over, the robot says why
            self._reflex = self._reflex or _names_in(str(e))
            self.counts["reflexes"] += 1
            self._ctl = None
            log.warning("franka_reflex", errors=self._reflex, message=str(e))
            return self._idle_state()
        except RuntimeError as e:  # NetworkException: no state within libfranka's own timeout
            log.warning("franka_network", message=str(e))
            return None
        return self._state(s)

    def _idle_state(self) -> RobotState | None:
        if self._robot is None:
            return None
        try:
            return self._state(self._robot.read_once())
        except RuntimeError as e:
            log.warning("franka_read_failed", message=str(e))
            return None

    def status_arrival_ns(self) -> int:
        """When libfranka handed the newest state over (readOnce returned): the loop times its reply from there."""
        return self._arrived_ns

    def _state(self, s) -> RobotState:
        now = self._arrived_ns = time.perf_counter_ns()
        ms = int(round(s.time.to_sec() * 1000.0))
        if self._last_id is not None and ms > self._last_id + 1:
            self.counts["gaps"] += 1
        self._last_id = ms
        self.counts["states"] += 1
        names = error_names(s.current_errors) or self._reflex
        mode = str(s.robot_mode)
        cause = stop_cause(names) if names or mode.endswith("Reflex") else StopCause.NONE
        if mode.endswith("Reflex") and cause is StopCause.NONE:
            cause = StopCause.ERROR
        e_stop = mode.endswith("UserStopped")
        status = RobotStatus(ready=self._ctl is not None or (self.cfg.dry_run and not names),
                             in_motion=bool(np.abs(np.asarray(s.dq)).max() > 1e-3),
                             stop=StopCause.E_STOP if e_stop else cause, e_stopped=e_stop,
                             code=int(round(s.control_command_success_rate * 1000)),
                             detail=("reflex: " + ", ".join(names)) if names else mode)
        wrench = self._sensor_reading(s) if self.ft_source == "robot" else np.zeros(6)
        return RobotState(seq=ms, time_s=ms * 1e-3, status=status, q=np.asarray(s.q, dtype=float),
                          qdot=np.asarray(s.dq, dtype=float), wrench=wrench, received_ns=now,
                          wrench_source=WrenchSource.ROBOT if self.ft_source == "robot" else WrenchSource.NONE)

    def _sensor_reading(self, s) -> np.ndarray:
        """The robot's external-wrench estimate at the sensor frame (K = EE = the sensor's measuring frame), as the
        sensor would read it: the tool's weight on it plus the contact's wrench."""
        O_T_EE = np.asarray(s.O_T_EE, dtype=float).reshape(4, 4).T  # column-major on the wire
        return weight_load(O_T_EE[:3, :3], self._mg, self._com) + np.asarray(s.K_F_ext_hat_K, dtype=float)

    # ------------------------------------------------------------------ commands
    def _send(self, seq: int, qdot: np.ndarray, last: bool) -> None:
        self._write(self._fr.JointVelocities(list(map(float, qdot))), last)

    def _send_torque(self, seq: int, tau: np.ndarray, last: bool) -> None:
        self._write(self._fr.Torques(list(map(float, tau))), last)

    def _write(self, cmd, last: bool) -> None:
        if self.cfg.dry_run:  # nothing is sent: what would have been is judged against the limits
            self._judge(cmd)
            return
        if self._ctl is None or self._finished:
            return
        fr = self._fr
        if last:
            cmd.motion_finished = True
            self._finished = True
        try:
            self._ctl.writeOnce(cmd)
            self.counts["commands"] += 1
        except fr.ControlException as e:
            self._reflex = self._reflex or _names_in(str(e))
            self.counts["reflexes"] += 1
            self._ctl = None
            log.warning("franka_reflex", errors=self._reflex, message=str(e))
        except RuntimeError as e:
            raise RobotError(f"the robot at {self.cfg.robot_host}: {e}") from None

    def _judge(self, cmd) -> None:
        if self.mode == "velocity":
            self.dry.feed(np.asarray(cmd.dq, dtype=float))
            return
        tau = np.asarray(cmd.tau_J, dtype=float)
        d = self.desc.torque
        self._dry_peaks["torque"] = max(self._dry_peaks["torque"], float(np.max(np.abs(tau) / np.array(d.tau_max))))
        rate = np.abs(tau - self._dry_tau) / (np.array(d.tau_rate_max) * (self.dt or PERIOD_S))
        self._dry_peaks["torque_rate"] = max(self._dry_peaks["torque_rate"], float(rate.max()))
        self._dry_tau = tau

    def _finish(self) -> None:
        """The motion's end: the last command (zero velocity, or the last torque) with motion_finished."""
        if self._ctl is not None and not self._finished:
            last = self._zero if self.mode == "velocity" else self._last_sent
            if self.mode == "velocity":
                self._send(0, last, True)
            else:
                self._send_torque(0, last, True)
        self._ctl = None

    def disconnect(self) -> None:
        self._ctl = None
        self._robot = None  # libfranka closes the connection when its Robot goes

    def counters(self) -> dict[str, int]:
        out = {**super().counters(), **self.counts}
        if self.cfg.dry_run:
            peaks = self.dry.peak if self.mode == "velocity" else self._dry_peaks
            out.update({f"would_send_peak_{k}_ratio": round(v, 4) for k, v in peaks.items()})
        return out


def _names_in(message: str) -> list[str]:
    """The error names in a libfranka message ('... aborted by reflex! ["a", "b"]')."""
    if "[" not in message:
        return []
    return error_names(message[message.index("["):message.rindex("]") + 1])


def build(ctx):
    """The registry's builder (robots/registry.py)."""
    from gac_runtime.model.registry import get_robot

    return FrankaRobot(ctx.settings, get_robot(ctx.robot.model), ctx.joint_speed_scale, ctx.period_s, ctx.actuation,
                       ctx.ft_source)
