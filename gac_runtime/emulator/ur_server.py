"""An emulated Universal Robots e-Series controller as ur_rtde meets one: the dashboard server (TCP 29999), RTDE
(TCP 30004, protocol 2, 500 Hz) and the script port (TCP 30003), in front of the emulated arm.

What ur_rtde 1.6.5 meets on a real UR, and so here (vendors.md section 2, docs/ur.md):
- the dashboard's text commands it sends (PolyscopeVersion, get serial number, is in remote control, robotmode,
  safetymode, safetystatus, programState, running, power on/off, brake release, unlock protective stop, close safety
  popup, restart safety, stop, play, pause, get robot model, quit, ...), each answered as PolyScope 5 answers;
- RTDE: the protocol version, the controller version, output recipes typed from UR's variable table (a name it does
  not have: NOT_FOUND; a frequency above 500 Hz refused), input recipes (a name another client holds: IN_USE),
  start/pause, the outputs every cycle at the recipe's frequency;
- the script port: ur_rtde's control script (``def rtde_control(): ... end``) starts the program (runtime_state
  PLAYING) and its register protocol is carried out natively (``ur_script.ControlScript``); another program is
  refused with a log line;
- what a UR does on its own: a protective stop on a contact force above ``controller.force_limit_n``, on a joint at its
  position limit and on a joint velocity beyond its speed limit (the program stops; "unlock protective stop" releases
  it); the joints' acceleration limits (the servo never steps beyond them); the program stopped when its watchdog
  (setWatchdog) sees no command for its period, or when the RTDE connection that set up its inputs closes;
- its emergency stop, as the pendant's button (SIGUSR1 presses it, SIGUSR2 releases it: a test's hand): the program
  stops, the arm brakes within its limits and powers off; released, it waits for power on and brake release.

realtime: a cycle every 2 ms of wall time; lockstep: a cycle per real-time command package (speedJ, servoJ), or after
``lockstep_timeout_s`` without one (a missed cycle); while no real-time command streams, a cycle every 2 ms.
"""

from __future__ import annotations

import contextlib
import re
import select
import signal
import socket
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from gac_runtime.common.config import ConfigValueError
from gac_runtime.common.errors import ProtocolError
from gac_runtime.common.log import get_logger
from gac_runtime.common.signals import stop_signals
from gac_runtime.core import geometry as G
from gac_runtime.emulator.controller import EmulatedController
from gac_runtime.emulator.ur_script import SCRIPT_NAME, ControlScript
from gac_runtime.transport import rtde as R
from gac_runtime.transport.protocol import Command, CommandFlags, StatusBits

log = get_logger(__name__)

CYCLE_S = 0.002  # e-Series: 500 Hz
# robot_mode (RTDE guide): the ones an emulated arm passes through
POWER_OFF, IDLE, RUNNING = 3, 5, 7
# safety_mode
NORMAL, PROTECTIVE_STOP, ROBOT_EMERGENCY_STOP = 1, 3, 7
# runtime_state
STOPPED, PLAYING = 1, 2
# safety_status_bits
IS_NORMAL_MODE, IS_PROTECTIVE_STOPPED, IS_STOPPED_DUE_TO_SAFETY = 1 << 0, 1 << 2, 1 << 10
IS_ROBOT_EMERGENCY_STOPPED, IS_EMERGENCY_STOPPED = 1 << 6, 1 << 7
# robot_status_bits
IS_POWER_ON, IS_PROGRAM_RUNNING = 1 << 0, 1 << 1
_ROBOT_MODE_NAMES = {POWER_OFF: "POWER_OFF", IDLE: "IDLE", RUNNING: "RUNNING"}
_SAFETY_MODE_NAMES = {NORMAL: "NORMAL", PROTECTIVE_STOP: "PROTECTIVE_STOP", ROBOT_EMERGENCY_STOP: "ROBOT_EMERGENCY_STOP"}
_JOINT_RUNNING = 253  # joint_mode: JOINT_RUNNING_MODE


@dataclass(frozen=True)
class UrEmulatorConfig:
    """emulator.yaml's ur: section."""

    version: str = "5.23.0.13079"  # PolyScope (the controller's RTDE version: major.minor.bugfix.build)
    serial_number: str = "20235500001"
    remote_control: bool = True  # the pendant's remote control on (ur_rtde needs it for a host not on this machine)
    powered: bool = True  # the arm starts powered on with its brakes released (robot mode RUNNING); false: POWER_OFF
    lockstep_timeout_s: float = 1.0  # lockstep: a cycle without a real-time command after this long (a missed one)

    def __post_init__(self):
        if not re.fullmatch(r"\d+\.\d+\.\d+\.\d+", self.version):
            raise ConfigValueError("version", f"expected major.minor.bugfix.build, got {self.version!r}")
        if not self.lockstep_timeout_s > 0:
            raise ConfigValueError("lockstep_timeout_s", "must be > 0")

    @property
    def numbers(self) -> tuple[int, int, int, int]:
        return tuple(int(x) for x in self.version.split("."))  # type: ignore[return-value]


class _Conn:
    """One TCP connection to one of the three servers."""

    def __init__(self, kind: str, sock: socket.socket, addr):
        self.kind, self.sock, self.addr = kind, sock, addr
        self.rx = bytearray()
        self.version = 1  # RTDE: protocol 1 until the client asks for 2
        self.outputs: R.Recipe | None = None
        self.inputs: dict[int, R.Recipe] = {}
        self.started = False
        self.every = 1  # outputs every N cycles (500 Hz / the recipe's frequency)


class UrServer:
    """The controller: its three servers, its registers, the running script and the arm."""

    def __init__(self, ctl: EmulatedController, host: str = "127.0.0.1", mode: str = "realtime",
                 cfg: UrEmulatorConfig = UrEmulatorConfig(), netft=None, ports=(R.DASHBOARD_PORT, R.PORT, R.SCRIPT_PORT)):
        self.ctl, self.mode, self.cfg, self.netft = ctl, mode, cfg, netft
        if netft is not None:
            netft.reading = lambda: ctl.last_wrench
        self.dof = ctl.robot.dof
        self.listeners: dict[str, socket.socket] = {}
        try:
            for kind, port in zip(("dashboard", "rtde", "script"), ports):
                s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                try:
                    s.bind((host, port))
                except OSError as e:
                    s.close()
                    raise OSError(e.errno, e.strerror, f"TCP {host}:{port}") from None
                s.listen(4)
                self.listeners[kind] = s
        except OSError:
            for s in self.listeners.values():
                s.close()
            raise
        self.address = self.listeners["rtde"].getsockname()
        self.scheme, self.cycle_s = "rtde", CYCLE_S
        self.conns: list[_Conn] = []
        self.in_int = dict.fromkeys(range(48), 0)
        self.in_double = dict.fromkeys(range(48), 0.0)
        self.input_holder: dict[str, _Conn] = {}  # input name -> the connection whose recipe writes it
        self.robot_mode = RUNNING if cfg.powered else POWER_OFF
        self.safety_mode = NORMAL
        self.script: ControlScript | None = None
        self.program_name = ""
        self.cycle_index = 0
        self._last_cmd_write = 0.0  # controller time of the last package writing the command register
        self._rt_due = False  # lockstep: a real-time command arrived since the last cycle
        self._stop = False
        self._estop_press = self._estop_release = False  # the pendant's button (signals: handled in the loop)
        self._session_conn: _Conn | None = None  # the connection holding the inputs: this session's client
        self._end_session_when_still = False
        self._ft_zero = np.zeros(6)
        m = ctl.physics.model
        self._wrist_adr = (int(m.sensor_adr[m.sensor("wrist_force").id]), int(m.sensor_adr[m.sensor("wrist_torque").id]))
        self._jacp, self._jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        self.counters = {"sessions": 0, "cycles": 0, "rt_commands": 0, "packages_in": 0, "packages_out": 0,
                         "bad_packets": 0, "protective_stops": 0, "watchdog_stops": 0, "scripts": 0,
                         "scripts_refused": 0, "dashboard_commands": 0, "cycles_missed": 0, "cycles_late": 0,
                         "emergency_stops": 0}

    def request_stop(self, *_):
        self._stop = True

    # ------------------------------------------------------------------ connections
    def _accept(self, kind: str) -> None:
        sock, addr = self.listeners[kind].accept()
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        c = _Conn(kind, sock, addr)
        self.conns.append(c)
        if kind == "dashboard":
            self._send(c, b"Connected: Universal Robots Dashboard Server\n")

    def _close(self, c: _Conn, why: str) -> None:
        if c not in self.conns:
            return
        self.conns.remove(c)
        c.sock.close()
        for name in [n for n, h in self.input_holder.items() if h is c]:
            del self.input_holder[name]
        if c is self._session_conn:  # the controlling client gone: its program stops, the session ends
            log.info("ur_client_gone", why=why, cycles=self.cycle_index)
            if self.script is not None:
                self.script.stop("the RTDE client that wrote its inputs disconnected")
            self._session_conn = None
            self._end_session_when_still = True

    def _send(self, c: _Conn, data: bytes) -> None:
        try:
            c.sock.sendall(data)
        except OSError as e:
            self._close(c, f"send: {e.strerror}")

    def _read(self, c: _Conn) -> None:
        try:
            data = c.sock.recv(65536)
        except OSError as e:
            return self._close(c, f"recv: {e.strerror}")
        if not data:
            return self._close(c, "closed")
        c.rx += data
        if c.kind == "dashboard":
            while b"\n" in c.rx:
                line, _, rest = bytes(c.rx).partition(b"\n")
                c.rx = bytearray(rest)
                self._dashboard(c, line.decode("utf-8", "replace").strip())
        elif c.kind == "script":
            self._script_text(c)
        else:
            try:
                packets = R.split(c.rx)
            except ProtocolError as e:
                self.counters["bad_packets"] += 1
                return self._close(c, f"bad RTDE stream: {e}")
            for p in packets:
                self._rtde(c, p)

    # ------------------------------------------------------------------ dashboard
    def _dashboard(self, c: _Conn, line: str) -> None:
        self.counters["dashboard_commands"] += 1
        cmd = line.lower()
        running = self.script is not None and self.script.running
        if cmd == "polyscopeversion":
            reply = f"URSoftware {self.cfg.version} (Dec 01 2026)"
        elif cmd == "get serial number":
            reply = self.cfg.serial_number
        elif cmd == "get robot model":
            reply = "UR5"
        elif cmd == "is in remote control":
            reply = "true" if self.cfg.remote_control else "false"
        elif cmd == "robotmode":
            reply = f"Robotmode: {_ROBOT_MODE_NAMES[self.robot_mode]}"
        elif cmd == "safetymode":
            reply = f"Safetymode: {_SAFETY_MODE_NAMES[self.safety_mode]}"
        elif cmd == "safetystatus":
            reply = f"Safetystatus: {_SAFETY_MODE_NAMES[self.safety_mode]}"
        elif cmd == "programstate":
            reply = f"{'PLAYING' if running else 'STOPPED'} {self.program_name or '<unnamed>'}"
        elif cmd == "running":
            reply = f"Program running: {'true' if running else 'false'}"
        elif cmd == "power on":
            if self.robot_mode == POWER_OFF:
                self.robot_mode = IDLE
            reply = "Powering on"
        elif cmd == "power off":
            self._program_stop("power off")
            self.robot_mode = POWER_OFF
            reply = "Powering off"
        elif cmd == "brake release":
            if self.robot_mode == IDLE:
                self.robot_mode = RUNNING
            reply = "Brake releasing"
        elif cmd == "unlock protective stop" and self.safety_mode == ROBOT_EMERGENCY_STOP:
            reply = "Failed to execute: unlock protective stop"  # an emergency stop is released at the button
        elif cmd == "unlock protective stop":
            if self.safety_mode == PROTECTIVE_STOP:
                self._unlock()
            reply = "Protective stop releasing"
        elif cmd in ("close safety popup", "close popup"):
            reply = "closing safety popup" if cmd == "close safety popup" else "closing popup"
        elif cmd == "restart safety":
            reply = "Restarting safety"
        elif cmd == "stop":
            reply = "Stopped" if running else "Failed to execute: stop"
            self._program_stop("dashboard stop")
        elif cmd == "play":
            reply = "Failed to execute: play"  # no .urp programs here: ur_rtde sends its script to 30003
        elif cmd == "pause":
            reply = "Failed to execute: pause"
        elif cmd == "get loaded program":
            reply = "No program loaded"
        elif cmd == "quit":
            self._send(c, b"Disconnected\n")
            return self._close(c, "quit")
        else:
            reply = f"could not understand: '{line}'"
        self._send(c, reply.encode() + b"\n")

    # ------------------------------------------------------------------ script port
    def _script_text(self, c: _Conn) -> None:
        """A whole program (``def name(): ... end`` at column 0, or ``sec``) starts it; ur_rtde's own is emulated."""
        text = c.rx.decode("utf-8", "replace")
        m = re.match(r"\s*(def|sec)\s+(\w+)\s*\(\s*\)\s*:", text)
        if m is None:
            if "\n" in text and not text.lstrip().startswith(("def", "sec")):
                self.counters["scripts_refused"] += 1
                log.warning("ur_script_not_emulated", first_line=text.strip().splitlines()[0][:80])
                c.rx.clear()
            return
        if not re.search(r"^end\s*$", text, re.MULTILINE):
            return  # the program is still arriving
        c.rx.clear()
        name = m.group(2)
        if name != SCRIPT_NAME:
            self.counters["scripts_refused"] += 1
            log.warning("ur_script_not_emulated", program=name)
            return
        if self.robot_mode != RUNNING or self.safety_mode != NORMAL:
            log.warning("ur_script_refused", program=name, robot_mode=_ROBOT_MODE_NAMES[self.robot_mode],
                        safety_mode=_SAFETY_MODE_NAMES[self.safety_mode])
            return
        upper = "# int register offset\n" not in text and "reg_offset_int = 24" in text
        self.script = ControlScript(self.dof, CYCLE_S, register_offset=24 if upper else 0)
        self.program_name = name
        self.counters["scripts"] += 1
        self._last_cmd_write = self.cycle_index * CYCLE_S
        log.info("ur_script_started", program=name, register_offset=self.script.off)

    # ------------------------------------------------------------------ RTDE
    def _rtde(self, c: _Conn, p: R.Packet) -> None:
        T = R.Type
        try:
            if p.type == T.REQUEST_PROTOCOL_VERSION:
                v = R.decode_protocol_version(p.payload)
                ok = v in (1, 2)
                if ok:
                    c.version = v
                return self._send(c, R.encode_accepted(p.type, ok))
            if p.type == T.GET_URCONTROL_VERSION:
                return self._send(c, R.encode_controller_version(*self.cfg.numbers))
            if p.type == T.CONTROL_PACKAGE_SETUP_OUTPUTS:
                return self._setup_outputs(c, p.payload)
            if p.type == T.CONTROL_PACKAGE_SETUP_INPUTS:
                return self._setup_inputs(c, p.payload)
            if p.type == T.CONTROL_PACKAGE_START:
                c.started = c.outputs is not None or bool(c.inputs)
                return self._send(c, R.encode_accepted(p.type, c.started))
            if p.type == T.CONTROL_PACKAGE_PAUSE:
                c.started = False
                return self._send(c, R.encode_accepted(p.type, True))
            if p.type == T.DATA_PACKAGE:
                return self._data(c, p.payload)
            raise R.FieldValueError(f"packet type {p.type} is not one a client sends")
        except ProtocolError as e:
            self.counters["bad_packets"] += 1
            log.warning("ur_bad_rtde_packet", type=p.type, error=str(e))
            self._send(c, R.encode_text_message(f"bad packet: {e}", level=1))

    def _setup_outputs(self, c: _Conn, payload: bytes) -> None:
        freq, names = R.decode_setup_outputs(payload, c.version)
        types = [R.OUTPUTS.get(n, R.NOT_FOUND) for n in names]
        if R.NOT_FOUND in types or not 0 < freq <= 1.0 / CYCLE_S:
            if R.NOT_FOUND in types:
                log.warning("ur_outputs_not_found", names=[n for n, t in zip(names, types) if t == R.NOT_FOUND])
            c.outputs = None
            return self._send(c, R.encode_setup_reply(R.Type.CONTROL_PACKAGE_SETUP_OUTPUTS, 0, types))
        c.outputs = R.Recipe(1, names, types, freq)
        c.every = max(1, int(round(1.0 / (freq * CYCLE_S))))
        self._send(c, R.encode_setup_reply(R.Type.CONTROL_PACKAGE_SETUP_OUTPUTS, 1, types))

    def _setup_inputs(self, c: _Conn, payload: bytes) -> None:
        names = R.decode_setup_inputs(payload)
        types = []
        for n in names:
            holder = self.input_holder.get(n)
            types.append(R.INPUTS.get(n, R.NOT_FOUND) if holder is None or holder is c else R.IN_USE)
        if R.NOT_FOUND in types or R.IN_USE in types:
            return self._send(c, R.encode_setup_reply(R.Type.CONTROL_PACKAGE_SETUP_INPUTS, 0, types))
        rid = len(c.inputs) + 1
        if rid > 255:
            return self._send(c, R.encode_setup_reply(R.Type.CONTROL_PACKAGE_SETUP_INPUTS, 0, types))
        c.inputs[rid] = R.Recipe(rid, names, types)
        for n in names:
            self.input_holder[n] = c
        if self._session_conn is None:  # a client that writes the inputs: a new session
            self._session_conn = c
            self._new_session()
        self._send(c, R.encode_setup_reply(R.Type.CONTROL_PACKAGE_SETUP_INPUTS, rid, types))

    def _data(self, c: _Conn, payload: bytes) -> None:
        recipe = c.inputs.get(R.recipe_id_of(payload))
        if recipe is None:
            raise R.FieldValueError(f"U: recipe {payload[0]} was not set up on this connection")
        values = recipe.decode(payload)
        self.counters["packages_in"] += 1
        for name, v in values.items():
            if name.startswith("input_int_register_"):
                i = int(name.rsplit("_", 1)[1])
                self.in_int[i] = int(v)
                if self.script is not None and i == self.script.off:
                    self._last_cmd_write = self.cycle_index * CYCLE_S
                    if int(v) in (9, 11):
                        self.counters["rt_commands"] += 1
                        self._rt_due = True
            elif name.startswith("input_double_register_"):
                self.in_double[int(name.rsplit("_", 1)[1])] = float(v)

    # ------------------------------------------------------------------ the arm
    def _new_session(self) -> None:
        """A client writing the inputs connected: the arm at a start pose drawn for this session, standing."""
        self.counters["sessions"] += 1
        self.ctl.start_session()
        self.ctl.watchdog_armed = False
        self.script = None
        self._end_session_when_still = False
        log.info("ur_session", session=self.counters["sessions"])

    def _program_stop(self, reason: str) -> None:
        if self.script is not None:
            self.script.stop(reason)

    def _protective_stop(self, reason: str) -> None:
        if self.safety_mode == PROTECTIVE_STOP:
            return
        self.safety_mode = PROTECTIVE_STOP
        self.counters["protective_stops"] += 1
        log.warning("ur_protective_stop", reason=reason, cycle=self.cycle_index)
        self._program_stop(f"protective stop: {reason}")

    def _unlock(self) -> None:
        """Unlock protective stop: the latched stop released where the arm stands."""
        self.safety_mode = NORMAL
        self.ctl.start_session(q0=self.ctl.physics.q)
        self.ctl.watchdog_armed = False
        log.info("ur_protective_stop_unlocked")

    def _emergency(self) -> None:
        """The pendant's button, pressed or released since the last cycle."""
        if self._estop_press:
            self._estop_press = False
            if self.safety_mode != ROBOT_EMERGENCY_STOP:
                self.safety_mode = ROBOT_EMERGENCY_STOP
                self.counters["emergency_stops"] += 1
                log.warning("ur_emergency_stop", cycle=self.cycle_index)
                self._program_stop("emergency stop")
        if self._estop_release:
            self._estop_release = False
            if self.safety_mode == ROBOT_EMERGENCY_STOP:
                self.safety_mode = NORMAL
                self.robot_mode = POWER_OFF  # released: power on and brake release before the arm moves again
                self.ctl.start_session(q0=self.ctl.physics.q)
                self.ctl.watchdog_armed = False
                log.info("ur_emergency_stop_released")
        if self.safety_mode == ROBOT_EMERGENCY_STOP and self.robot_mode != POWER_OFF and not self._moving():
            self.robot_mode = POWER_OFF  # braked to a stand: the arm's power goes

    def _cycle(self) -> None:
        """One 2 ms cycle: the script's command taken, the arm moved, the safety checked, the outputs sent."""
        self._emergency()
        ctl, s = self.ctl, self.script
        now = self.cycle_index * CYCLE_S
        qdot = np.zeros(self.dof)
        if s is not None:
            if s.running and s.watchdog_period_s is not None and now - self._last_cmd_write > s.watchdog_period_s:
                self.counters["watchdog_stops"] += 1
                log.warning("ur_watchdog_stop", silent_s=round(now - self._last_cmd_write, 4))
                s.stop("watchdog: no command within its period")
            qdot = s.step(self.in_int.__getitem__, self.in_double.__getitem__, ctl.servo_reference())
            if s.zero_ft_requested:
                s.zero_ft_requested = False
                self._ft_zero = self._wrist_raw()
        beyond = np.abs(qdot) > np.asarray(ctl.qdot_max) * (1 + 1e-9)
        if beyond.any() and self.safety_mode == NORMAL:
            j = int(np.argmax(beyond))
            self._protective_stop(f"joint {j + 1} speed {qdot[j]:.3f} rad/s beyond its limit {ctl.qdot_max[j]:.3f}")
        if self.safety_mode != NORMAL or self.robot_mode != RUNNING:
            qdot = np.zeros(self.dof)  # stopped: the servo decelerates within the acceleration limits
        ctl.advance(Command(ctl.seq, CommandFlags(0), np.array(qdot, dtype=float)))  # (a copy: the script may keep its own)
        if self.safety_mode == NORMAL:
            if ctl.bits & StatusBits.PROTECTIVE_STOP:
                self._protective_stop(f"contact force above {ctl.cfg.force_limit_n:g} N")
            elif ctl.bits & StatusBits.ERROR:
                self._protective_stop(f"joint position limit ({ctl.error.name})")
        if self._end_session_when_still and not self._moving():  # the client gone and the arm standing
            self._end_session_when_still = False
            ctl.end_session()
        self.cycle_index += 1
        self.counters["cycles"] += 1
        self._publish()
        if self.netft is not None:
            self.netft.publish()

    # ------------------------------------------------------------------ outputs
    def _wrist_raw(self) -> np.ndarray:
        """The e-Series wrist sensor: the tool stack's wrench on the flange, flange frame, uncompensated."""
        d, (f, t) = self.ctl.physics.data, self._wrist_adr
        return -np.concatenate((d.sensordata[f:f + 3], d.sensordata[t:t + 3]))

    def _values(self) -> dict[str, object]:
        ctl, ph = self.ctl, self.ctl.physics
        q, dq = ph.q_view.tolist(), ph.qdot_view.tolist()
        g = ph.site_pose(ph.flange_site)  # the TCP: the flange (no TCP offset set)
        mujoco.mj_jacSite(ph.model, ph.data, self._jacp, self._jacr, ph.flange_site)
        qd = ph.qdot_view
        v = np.concatenate((self._jacp[:, ph.dof_adr] @ qd, self._jacr[:, ph.dof_adr] @ qd))
        W_s = ctl.contact_wrench()  # the contact at the ATI's frame; the same wrench at the TCP, base axes:
        g_s = ph.site_pose(ph.ft_site)
        W_tcp = G.adjoint(G.se3_inverse(g_s, check=False) @ g, check=False).T @ W_s
        Rt = g[:3, :3]
        pose = [*g[:3, 3].tolist(), *G.log_so3(Rt).tolist()]
        s = self.script
        running = s is not None and s.running
        status_bits = (IS_POWER_ON if self.robot_mode in (IDLE, RUNNING) else 0) | (IS_PROGRAM_RUNNING if running else 0)
        safety_bits = IS_NORMAL_MODE if self.safety_mode == NORMAL else IS_STOPPED_DUE_TO_SAFETY | (
            IS_PROTECTIVE_STOPPED if self.safety_mode == PROTECTIVE_STOP else IS_ROBOT_EMERGENCY_STOPPED | IS_EMERGENCY_STOPPED)
        ref = ctl.servo_reference().tolist()
        out = {"timestamp": self.cycle_index * CYCLE_S, "actual_q": q, "actual_qd": dq, "target_q": ref,
               "target_qd": (s.velocity.tolist() if s is not None else [0.0] * 6), "target_qdd": [0.0] * 6,
               "actual_TCP_pose": pose, "target_TCP_pose": pose,
               "actual_TCP_speed": v.tolist(), "target_TCP_speed": v.tolist(),
               "actual_TCP_force": [*(Rt @ W_tcp[:3]).tolist(), *(Rt @ W_tcp[3:]).tolist()],
               "ft_raw_wrench": (self._wrist_raw() - self._ft_zero).tolist(),
               "actual_current_as_torque": ph.data.qfrc_actuator[ph.dof_adr].tolist(),
               "robot_mode": self.robot_mode, "safety_mode": self.safety_mode, "safety_status": self.safety_mode,
               "runtime_state": PLAYING if running else STOPPED, "robot_status_bits": status_bits,
               "safety_status_bits": safety_bits, "joint_mode": [_JOINT_RUNNING] * 6, "speed_scaling": 1.0,
               "target_speed_fraction": 1.0, "actual_main_voltage": 48.0, "actual_robot_voltage": 48.0,
               "joint_temperatures": [30.0] * 6, "actual_joint_voltage": [48.0] * 6}
        if s is not None:
            for i, val in s.out_int.items():
                out[f"output_int_register_{s.off + i}"] = val
            for i, val in s.out_double.items():
                out[f"output_double_register_{s.off + i}"] = val
        if s is not None and s.payload is not None:
            out["payload"], out["payload_cog"] = s.payload[0], list(s.payload[1])
        return out

    def _publish(self) -> None:
        due = [c for c in self.conns if c.kind == "rtde" and c.started and c.outputs is not None
               and self.cycle_index % c.every == 0]
        if not due:
            return
        values = self._values()
        for c in due:
            r = c.outputs
            row = [self._input(n) if n.startswith("input_") else values[n] if n in values else _zero(t)
                   for n, t in zip(r.names, r.types)]
            self._send(c, r.encode(row))
            self.counters["packages_out"] += 1

    def _input(self, name: str):
        i = int(name.rsplit("_", 1)[1])
        return self.in_int[i] if "int" in name else self.in_double[i]

    # ------------------------------------------------------------------ the loop
    def _streaming(self) -> bool:
        s = self.script
        return s is not None and s.running and s.motion.kind in ("speed", "servo")

    def serve(self, max_sessions: int | None = None, max_duration_s: float | None = None) -> dict:
        t_end = None if max_duration_s is None else time.monotonic() + max_duration_s
        next_t = last_cycle = time.monotonic()
        done_at = None
        with stop_signals(self.request_stop), _emergency_button(self):
            while not self._stop:
                now = time.monotonic()
                if t_end is not None and now >= t_end:
                    break
                if max_sessions is not None and self.counters["sessions"] >= max_sessions and \
                        self._session_conn is None and not self._moving():
                    # the last session is over: its client's other connections (the receive interface, the dashboard)
                    # close on their own first, as a controller's stay open for them
                    done_at = done_at if done_at is not None else now
                    if not self.conns or now - done_at > 1.0:
                        break
                if self.mode == "realtime" and now >= next_t:
                    if now - next_t > 0.5 * CYCLE_S:
                        self.counters["cycles_late"] += 1
                    self._cycle()
                    next_t += CYCLE_S
                    if next_t <= now:
                        next_t = now + CYCLE_S
                elif self.mode == "lockstep":
                    own = not self._streaming()
                    if self._rt_due or (own and now - last_cycle >= CYCLE_S) or \
                            now - last_cycle >= self.cfg.lockstep_timeout_s:
                        if not self._rt_due and not own:
                            self.counters["cycles_missed"] += 1
                        self._rt_due = False
                        self._cycle()
                        last_cycle = time.monotonic()
                        continue
                socks = list(self.listeners.values()) + [c.sock for c in self.conns] + \
                    ([self.netft.sock] if self.netft is not None else [])
                if self.mode == "realtime":
                    wait = max(0.0, next_t - time.monotonic())
                else:
                    wait = CYCLE_S if not self._streaming() else self.cfg.lockstep_timeout_s
                r, _, _ = select.select(socks, [], [], wait)
                for kind, s in self.listeners.items():
                    if s in r:
                        self._accept(kind)
                for c in list(self.conns):
                    if c.sock in r:
                        self._read(c)
                if self.netft is not None and self.netft.sock in r:
                    self.netft.poll()
        for c in list(self.conns):
            self._close(c, "emulator stopping")
        for s in self.listeners.values():
            s.close()
        if self.netft is not None:
            self.netft.close()
        c = self.counters
        ac = self.ctl.counters
        return {"ur": dict(c), "sessions_done": c["sessions"], "rx": {"ProtocolError": c["bad_packets"]},
                "controller": {"cycles": c["cycles"], "commands_valid": c["rt_commands"], "commands_stale": 0,
                               "cycles_missed": c["cycles_missed"], "watchdog_stops": c["watchdog_stops"],
                               "protective_stops": c["protective_stops"], "error_stops": 0,
                               "limit_violations": ac.limit_violations, "peak_force_n": ac.peak_force_n},
                "protocol": "ur", "arm": ac.as_dict(),
                **({"netft": dict(self.netft.rx)} if self.netft is not None else {})}

    def _moving(self) -> bool:
        return bool(np.abs(self.ctl.physics.qdot_view).max() > 1e-3)


def _zero(t: str):
    """A value of RTDE type ``t`` for a variable the emulated controller does not model (zeros)."""
    if t in R.WIDTH:
        return [0] * R.WIDTH[t] if "INT" in t else [0.0] * R.WIDTH[t]
    return 0.0 if t == "DOUBLE" else (False if t == "BOOL" else 0)


@contextlib.contextmanager
def _emergency_button(server: UrServer):
    """SIGUSR1 presses the emulated pendant's emergency stop, SIGUSR2 releases it (handled at the next cycle)."""
    def press(*_):
        server._estop_press = True

    def release(*_):
        server._estop_release = True

    old = signal.signal(signal.SIGUSR1, press), signal.signal(signal.SIGUSR2, release)
    try:
        yield
    finally:
        signal.signal(signal.SIGUSR1, old[0])
        signal.signal(signal.SIGUSR2, old[1])


def serve_ur(controller: EmulatedController, cfg, netft=None, viewer: bool = False) -> UrServer:
    """RTDE's side of `gac emulator --robot ur5e --protocol rtde` (robots/registry.py names it): the given controller at
    500 Hz on the fixed ports 29999, 30003 and 30004 of --host (ur_rtde always connects there)."""
    from dataclasses import replace

    emu = replace(controller.cfg, cycle_s=CYCLE_S, physics_timestep_s=min(controller.cfg.physics_timestep_s, CYCLE_S),
                  watchdog_cycles=10 ** 9, refuse_beyond_limits=False)  # the watchdog and the limits are the UR's here
    ctl = EmulatedController(controller.robot, emu, controller.task, seed=controller.seed)
    ctl.check_commands = False
    return UrServer(ctl, cfg.server.host, cfg.server.mode, cfg.ur, netft=netft)
