"""``UrRobot``: a Universal Robots e-Series arm over RTDE, through ur_rtde, behind the same ``Robot`` interface.

connect: the dashboard's pre-flight (robot mode RUNNING, safety mode NORMAL, remote control on, no other program
playing), RTDE's receive interface (the state at the controller's 500 Hz), then the control interface, which uploads
ur_rtde's control script, and its RTDE watchdog (the program stops when no command comes for 1 / watchdog_hz). Each
tick reads the newest state and answers it with ``speedJ`` (the joint velocities the shared limiter let through, the
acceleration the arm's limit, the time one cycle); ``stop`` decelerates within the limits, then ``speedStop`` and
``stopScript``. A protective stop, an e-stop or a stopped program becomes a stopped state that names it.
"""

from __future__ import annotations

import re
import time

import numpy as np

from gac_runtime.common.errors import PreflightError, RobotError
from gac_runtime.common.log import get_logger
from gac_runtime.core import geometry as G
from gac_runtime.core.limits import StreamCheck
from gac_runtime.core.statics import GRAVITY_WORLD, weight_load
from gac_runtime.model.description import RobotDescription
from gac_runtime.model.state import RobotState, RobotStatus, StopCause, WrenchSource
from gac_runtime.robots.base import Robot
from gac_runtime.robots.ur.config import UrConfig

log = get_logger(__name__)

PERIOD_S = 0.002  # an e-Series controller's cycle (RTDE at 500 Hz)
RUNNING, PLAYING = 7, 2  # robot_mode, runtime_state
NORMAL_SAFETY = 1  # safety_mode
# safety_status_bits (RTDE guide)
_PROTECTIVE, _SYSTEM_ESTOP, _ROBOT_ESTOP, _ESTOP, _VIOLATION, _FAULT = 1 << 2, 1 << 5, 1 << 6, 1 << 7, 1 << 8, 1 << 9
_ROBOT_MODES = {-1: "NO_CONTROLLER", 0: "DISCONNECTED", 1: "CONFIRM_SAFETY", 2: "BOOTING", 3: "POWER_OFF",
                4: "POWER_ON", 5: "IDLE", 6: "BACKDRIVE", 7: "RUNNING", 8: "UPDATING_FIRMWARE"}
# what the state is read as (RTDEReceiveInterface's recipe, narrowed to it)
VARIABLES = ["timestamp", "actual_q", "actual_qd", "actual_TCP_pose", "actual_TCP_force", "robot_mode", "safety_mode",
             "safety_status_bits", "runtime_state", "speed_scaling"]


def _ur():
    try:
        import dashboard_client
        import rtde_control
        import rtde_receive
    except ImportError:
        raise RobotError("--link ur needs ur_rtde: pip install 'gac_runtime[ur]' (ur-rtde 1.6.5)") from None
    return dashboard_client, rtde_control, rtde_receive


def stop_of(safety_bits: int, robot_mode: int, runtime_state: int, script_started: bool) -> tuple[StopCause, str]:
    """Why the arm does not take commands (NONE: it does)."""
    if safety_bits & (_SYSTEM_ESTOP | _ROBOT_ESTOP | _ESTOP):
        return StopCause.E_STOP, "emergency stop"
    if safety_bits & _PROTECTIVE:
        return StopCause.PROTECTIVE, "protective stop"
    if safety_bits & (_VIOLATION | _FAULT):
        return StopCause.ERROR, "safety violation or fault"
    if robot_mode != RUNNING:
        return StopCause.ERROR, f"robot mode {_ROBOT_MODES.get(robot_mode, robot_mode)}"
    if script_started and runtime_state != PLAYING:
        return StopCause.WATCHDOG, "the control script stopped (its RTDE watchdog, a stop on the pendant)"
    return StopCause.NONE, ""


class UrRobot(Robot):
    actuations = ("velocity",)

    def __init__(self, cfg: UrConfig, robot: RobotDescription, joint_speed_scale: float = 1.0,
                 period_s: float = PERIOD_S, ft_source: str = "robot"):
        super().__init__(limits=robot.joint_limits(joint_speed_scale), dt=period_s)
        self.cfg, self.desc = cfg, robot
        self.ft_source = ft_source
        self._db = self._rc = self._rr = None
        self._acc = float(np.max(robot.qddot_max))  # speedJ's acceleration: the limiter shapes every axis within it
        self._mg = np.array(GRAVITY_WORLD) * robot.tool_mass
        self._com = np.array(robot.tool_com_ft)
        self._flange_T_ft = np.array(robot.flange_T_ft)
        self._last_stamp = None
        self._arrived_ns = 0
        self._script = False
        self.counts = {"states": 0, "commands": 0, "commands_refused": 0, "gaps": 0}
        self.dry = StreamCheck(robot.joint_limits(1.0), period_s)

    @property
    def is_connected(self) -> bool:
        return self._rr is not None

    # ------------------------------------------------------------------ connect
    def connect(self, timeout_s: float | None = None) -> RobotState:
        dashboard_client, rtde_control, rtde_receive = _ur()
        if abs((self.dt or 0.0) - PERIOD_S) > 1e-9:
            raise PreflightError(f"an e-Series controller cycles every 2 ms; controller.period_s is {self.dt:g} s "
                                 "(set --period 0.002)")
        host = self.cfg.robot_host
        end = time.monotonic() + (self.cfg.connect_timeout_s if timeout_s is None else timeout_s)
        while True:  # a controller not listening yet (booting, an emulator starting) is asked again until the timeout
            try:
                db = dashboard_client.DashboardClient(host)
                db.connect()
                break
            except RuntimeError as e:
                if time.monotonic() >= end:
                    raise RobotError(f"no UR dashboard server at {host}:29999: {e} (is the controller on and on the "
                                     f"network, or the emulator running on {host}?)") from None
                time.sleep(0.1)
        self._db = db
        try:
            self._preflight(db)
            self._rr = rtde_receive.RTDEReceiveInterface(host, 1.0 / PERIOD_S, VARIABLES)
            if not self.cfg.dry_run:
                self._rc = rtde_control.RTDEControlInterface(host, 1.0 / PERIOD_S)
                self._script = True
                if not self._rc.setWatchdog(self.cfg.watchdog_hz):
                    raise PreflightError("the control script did not take its RTDE watchdog (setWatchdog)")
                if self.cfg.payload_kg is not None:
                    self._rc.setPayload(self.cfg.payload_kg, list(self.cfg.payload_cog_m))
        except PreflightError:
            self.disconnect()
            raise
        except RuntimeError as e:  # ur_rtde's exceptions: a recipe refused, the script not starting, the link lost
            self.disconnect()
            raise PreflightError(f"the controller at {host} did not start the control script: {e}") from None
        self._start_stream()
        self._last_stamp = None
        log.info("ur_connected", host=host, dry_run=self.cfg.dry_run, watchdog_hz=self.cfg.watchdog_hz)
        state = self._read_state(1.0, None, 0.0)
        if state is None:
            self.disconnect()
            raise RobotError(f"no state from the controller at {host} within 1 s")
        return self._deliver(state)

    def _preflight(self, db) -> None:
        """The dashboard's word before anything moves: powered and brakes released, no safety stop, remote control on,
        and no program of someone else's playing (ur_rtde would kill it)."""
        safety = db.safetystatus().strip()  # first: an emergency stop also powers the arm off
        if not safety.endswith("NORMAL"):
            raise PreflightError(f"the robot's safety is not normal ({safety}): clear the stop on the pendant")
        mode = db.robotmode().strip()
        if not mode.endswith("RUNNING"):
            raise PreflightError(f"the robot is not running ({mode}): power it on and release its brakes (the pendant, "
                                 "or the dashboard's power on / brake release)")
        version = re.search(r"(\d+)\.(\d+)\.\d+\.\d+", db.polyscopeVersion())
        if version is not None and (int(version[1]), int(version[2])) >= (5, 6) and not db.isInRemoteControl():
            # (remote control came with PolyScope 5.6: ur_rtde's check says false on an older one, not local)
            raise PreflightError("the robot is in local control: switch the pendant to remote control")
        if db.running():
            raise PreflightError(f"a program is playing on the robot ({db.programState().strip()}): stop it first")

    # ------------------------------------------------------------------ states
    def _read_state(self, timeout_s: float, due_ns: int | None, spin_s: float) -> RobotState | None:
        """The newest state: the receive interface's values once its timestamp moves (polled; ur_rtde fills them from
        its own thread), or None after ``timeout_s``."""
        rr = self._rr
        if rr is None or not rr.isConnected():  # the controller gone: no state (the loop stops on the silence)
            return None
        end = time.perf_counter() + timeout_s
        grace = True
        while True:
            stamp = rr.getTimestamp()
            if stamp != self._last_stamp:
                break
            if time.perf_counter() >= end:
                if not grace:
                    return None
                # one more look two cycles on: ur_rtde's own thread may hold a package it has not handed over yet (a
                # host that paused this process paused that thread too, and the deadline passed meanwhile)
                grace = False
                end = time.perf_counter() + 2 * PERIOD_S
            time.sleep(0.0001 if due_ns is None or time.perf_counter_ns() < due_ns - spin_s * 1e9 else 0.0)
        return self._state(rr, stamp)

    def status_arrival_ns(self) -> int:
        return self._arrived_ns

    def _state(self, rr, stamp: float) -> RobotState:
        now = self._arrived_ns = time.perf_counter_ns()
        seq = int(round(stamp / PERIOD_S))
        if self._last_stamp is not None and seq > int(round(self._last_stamp / PERIOD_S)) + 1:
            self.counts["gaps"] += 1
        self._last_stamp = stamp
        self.counts["states"] += 1
        bits, mode, runtime = int(rr.getSafetyStatusBits()), int(rr.getRobotMode()), int(rr.getRuntimeState())
        cause, detail = stop_of(bits, mode, runtime, self._script)
        q, qd = np.asarray(rr.getActualQ(), dtype=float), np.asarray(rr.getActualQd(), dtype=float)
        status = RobotStatus(ready=cause is StopCause.NONE and (self._script or self.cfg.dry_run),
                             in_motion=bool(np.abs(qd).max() > 1e-3), stop=cause,
                             e_stopped=cause is StopCause.E_STOP, safety_scale=float(rr.getSpeedScaling()) or 1.0,
                             code=bits, detail=detail)
        robot_ft = self.ft_source == "robot"
        wrench = self._sensor_reading(rr) if robot_ft else np.zeros(6)
        return RobotState(seq=seq, time_s=stamp, status=status, q=q, qdot=qd, wrench=wrench, received_ns=now,
                          wrench_source=WrenchSource.ROBOT if robot_ft else WrenchSource.NONE)

    def _sensor_reading(self, rr) -> np.ndarray:
        """The wrist sensor's payload-compensated wrench (actual_TCP_force: at the TCP, base axes) moved to the F/T
        frame, as a sensor there would read it: the tool's weight on it plus the contact's wrench."""
        pose = np.asarray(rr.getActualTCPPose(), dtype=float)
        g_tcp = G.make_pose(G.exp_so3(pose[3:]), pose[:3])
        g_ft = g_tcp @ self._flange_T_ft  # the TCP is the flange (no TCP offset set)
        W = np.asarray(rr.getActualTCPForce(), dtype=float)
        R = g_ft[:3, :3]
        f = W[:3]
        m = W[3:] + np.cross(g_tcp[:3, 3] - g_ft[:3, 3], f)  # the moment about the F/T frame's origin
        return weight_load(R, self._mg, self._com) + np.concatenate((R.T @ f, R.T @ m))

    # ------------------------------------------------------------------ commands
    def _send(self, seq: int, qdot: np.ndarray, last: bool) -> None:
        if self.cfg.dry_run:  # nothing is sent: what would have been is judged against the limits
            self.dry.feed(np.asarray(qdot, dtype=float))
            return
        if self._rc is None:
            return
        if not self._rc.isConnected():  # ur_rtde would reconnect inside the call, for as long as it takes
            self.counts["commands_refused"] += 1
            return
        try:
            ok = self._rc.speedJ(list(map(float, qdot)), self._acc, PERIOD_S)
        except RuntimeError as e:
            raise RobotError(f"the controller at {self.cfg.robot_host}: {e}") from None
        self.counts["commands" if ok else "commands_refused"] += 1

    def _finish(self) -> None:
        """The stream's end: speedStop within the limits, then the script stopped (the arm stands, its brakes hold)."""
        rc, self._rc = self._rc, None
        if rc is None:
            return
        if not (rc.isConnected() and self._rr is not None and self._rr.isConnected()):
            # the controller is gone: speedStop would wait for its answer (ur_rtde: up to 300 s); its watchdog stops it
            log.warning("ur_link_lost", host=self.cfg.robot_host)
            return
        try:
            rc.speedStop(self._acc)
            rc.stopScript()
        except RuntimeError as e:
            log.warning("ur_stop_failed", message=str(e))
        finally:
            rc.disconnect()

    def disconnect(self) -> None:
        for name in ("_rc", "_rr", "_db"):
            c = getattr(self, name)
            setattr(self, name, None)
            if c is not None and c.isConnected():  # (a lost one: ur_rtde's disconnect would wait on it)
                try:
                    c.disconnect()
                except RuntimeError:
                    pass
        self._script = False

    def counters(self) -> dict[str, int]:
        out = {**super().counters(), **self.counts}
        if self.cfg.dry_run:
            out.update({f"would_send_peak_{k}_ratio": round(v, 4) for k, v in self.dry.peak.items()})
        return out


def build(ctx):
    """The registry's builder (robots/registry.py)."""
    from gac_runtime.model.registry import get_robot

    return UrRobot(ctx.settings, get_robot(ctx.robot.model), ctx.joint_speed_scale, ctx.period_s, ctx.ft_source)
