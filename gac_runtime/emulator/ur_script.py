"""ur_rtde's control script (``rtde_control.script``, uploaded to port 30003) carried out natively: its register
protocol and the motions it runs, one controller cycle (2 ms, a URScript ``sync()``) at a time.

The script's main loop, as ur_rtde 1.6.5 ships it: the command id is ``input_int_register_0`` (+24 with
FLAG_UPPER_RANGE_REGISTERS); it reports in ``output_int_register_0``: 1 ready, 2 done. A real-time command (speedJ 9,
speedL 10, servoJ 11, ...) is taken every cycle and answered ready; any other runs once, answers done, and waits for
command 0 before the next. Emulated: speedJ (a joint-velocity target reached at the leading axis's acceleration
``a``, re-read every ``t``), servoJ (see ``_servo``), speedStop / servoStop / stopJ (decelerate at ``a``, then done),
setWatchdog (``rtde_set_watchdog(input_int_register_0, f, "stop")``), setPayload, zeroFtSensor, stopScript (255). Any
other command stops the script with a log line naming it (ur_rtde's call then returns false: "script is not running"),
never a silent success.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gac_runtime.common.log import get_logger

log = get_logger(__name__)

READY, DONE = 1, 2  # output_int_register_0
NO_CMD, SPEEDJ, SERVOJ, SPEED_STOP, SERVO_STOP, STOPJ = 0, 9, 11, 15, 16, 34
SET_PAYLOAD, ZERO_FT_SENSOR, SET_WATCHDOG, STOP_SCRIPT = 17, 8, 35, 255
# the script's real-time commands: processed every cycle and answered ready (its main loop's list)
REALTIME = frozenset({24, 11, 9, 10, 6, 25, 26, 27, 38, 58})
SCRIPT_NAME = "rtde_control"  # ur_rtde's program: def rtde_control(): ... end


@dataclass
class Motion:
    """What the arm is doing: ``kind`` None (standing), "speed", "servo" or "stop" (decelerating at ``acc``)."""

    kind: str | None = None
    target: np.ndarray | None = None  # speed: joint velocities, rad/s; servo: joint positions, rad
    acc: float = 0.0  # rad/s^2, of the leading axis
    period_cycles: int = 1  # speed: the target is re-read every t (speedj's time argument)
    lookahead_s: float = 0.1
    gain: float = 300.0


class ControlScript:
    """The running script's state: registers in, velocities out (``step``); ``running`` False once it has stopped."""

    def __init__(self, dof: int, cycle_s: float, register_offset: int = 0):
        self.dof, self.dt, self.off = dof, cycle_s, register_offset
        self.running = True
        self.executing = False  # a non-real-time command taken, waiting for command 0
        self.motion = Motion()
        self.velocity = np.zeros(dof)  # what the script commands the joints now, rad/s
        self.out_int = {0: READY, 1: 0, 2: 0}
        self.out_double = dict.fromkeys(range(6), 0.0)
        self.watchdog_period_s: float | None = None
        self.payload: tuple[float, tuple[float, float, float]] | None = None
        self.zero_ft_requested = False
        self.stop_reason: str | None = None
        self._pending_done = False  # a deceleration that answers done when the arm stands
        self._cycle = 0

    def stop(self, reason: str) -> None:
        """The program stops (stopScript, a watchdog, a protective stop, a command not emulated)."""
        if self.running:
            self.running = False
            self.stop_reason = reason
            log.info("ur_script_stopped", reason=reason, cycle=self._cycle)

    def step(self, reg_int, reg_double, q_ref: np.ndarray) -> np.ndarray:
        """One cycle of the main loop: the command in the registers taken, this cycle's joint velocities returned.
        ``reg_int`` / ``reg_double``: the input registers by index (the offset added here); ``q_ref``: the joints'
        position reference (servoJ tracks its target from it)."""
        self._cycle += 1
        if self.running:
            cmd = int(reg_int(self.off))
            if cmd in REALTIME:
                self._process(cmd, reg_int, reg_double)
                self.out_int[0] = READY
            elif cmd == NO_CMD:
                self.executing = False
                if not self._pending_done:
                    self.out_int[0] = READY
            elif not self.executing:
                self.executing = True
                self._process(cmd, reg_int, reg_double)
                if self.running and cmd != STOP_SCRIPT and not self._pending_done:
                    self.out_int[0] = DONE
        elif self.motion.kind in ("speed", "servo"):  # a stopped program's motion ends (the controller stops the arm)
            self.motion = Motion("stop", acc=0.0)
        return self._move(q_ref)

    # ------------------------------------------------------------------ commands
    def _process(self, cmd: int, reg_int, reg_double) -> None:
        o = self.off
        if cmd == SPEEDJ:
            a, t = float(reg_double(o + 6)), float(reg_double(o + 7))
            m = self.motion
            if m.kind != "speed":
                self.motion = m = Motion("speed", np.zeros(self.dof))
            if self._cycle % m.period_cycles == 0 or m.target is None:  # speedj(qd, a, t) returns after t: re-read then
                m.target = np.array([reg_double(o + i) for i in range(self.dof)])
                m.acc = a
                m.period_cycles = max(1, int(round(t / self.dt))) if t > 0 else 1
        elif cmd == SERVOJ:
            target = np.array([reg_double(o + i) for i in range(self.dof)])
            self.motion = Motion("servo", target, lookahead_s=float(reg_double(o + 9)), gain=float(reg_double(o + 10)))
        elif cmd in (SPEED_STOP, SERVO_STOP, STOPJ):
            self.motion = Motion("stop", acc=float(reg_double(o)))
            self._pending_done = True
        elif cmd == SET_WATCHDOG:
            f = float(reg_double(o))
            self.watchdog_period_s = 1.0 / f if f > 0 else None
            log.info("ur_watchdog_set", min_frequency_hz=f)
        elif cmd == SET_PAYLOAD:
            self.payload = (float(reg_double(o)), tuple(float(reg_double(o + i)) for i in (1, 2, 3)))
        elif cmd == ZERO_FT_SENSOR:
            self.zero_ft_requested = True
        elif cmd == STOP_SCRIPT:
            self.stop("stopScript")
        else:
            log.warning("ur_command_not_emulated", command=cmd)
            self.stop(f"command {cmd} is not emulated")

    # ------------------------------------------------------------------ motion
    def _move(self, q_ref: np.ndarray) -> np.ndarray:
        m, v, dt = self.motion, self.velocity, self.dt
        if m.kind == "speed":
            self.velocity = _toward(v, m.target, m.acc * dt)
        elif m.kind == "servo":
            self.velocity = self._servo(q_ref)
        elif m.kind == "stop":
            acc = m.acc if m.acc > 0 else np.inf  # 0: the controller's own stop (its limits shape it)
            self.velocity = _toward(v, np.zeros(self.dof), acc * dt)
            if not self.velocity.any():
                self.motion = Motion()
                if self._pending_done:
                    self._pending_done = False
                    if self.running:
                        self.out_int[0] = DONE
        return self.velocity

    def _servo(self, q_ref: np.ndarray) -> np.ndarray:
        """servoJ, approximated: the position reference follows the target at a first-order lag of the lookahead time,
        stiffened by gain/300 (300: URScript's default); the arm's own limits shape the rest."""
        m = self.motion
        tau = max(m.lookahead_s, self.dt) * 300.0 / max(m.gain, 1.0)
        return (m.target - q_ref) / max(tau, self.dt)


def _toward(v: np.ndarray, target: np.ndarray, step: float) -> np.ndarray:
    """v moved toward target, the leading axis by at most ``step`` (the others scaled: all arrive together)."""
    d = target - v
    lead = float(np.abs(d).max()) if d.size else 0.0
    if lead <= step:
        return target.astype(float, copy=True)
    return v + d * (step / lead)
