"""An emulated FR3 behind Franka's FCI (version 10): TCP commands on port 1337, the state at 1 kHz over UDP.

What libfranka meets on a real FR3, and so here (vendors.md section 1, docs/franka.md):
- Connect with a version check (another version: INCOMPATIBLE_LIBRARY_VERSION and the connection closed); the state
  streams to the client's UDP port every millisecond from then on, message_id +1 each;
- Move: the external controller (torque, ``tau_J_d`` without gravity: the robot compensates it) or the joint-velocity
  motion generator over the joint impedance; the first reply MOTION_STARTED once the state shows the mode, the second
  SUCCESS when the client finishes the motion, REFLEX_ABORTED on a reflex; StopMove ends a motion (its Move: PREEMPTED);
- reflexes, each with its flag in ``errors`` (and ``reflex_reason``, the last motion's) and robot mode REFLEX until
  AutomaticErrorRecovery: 20 commands missed in a row (communication_constraints_violation), a torque step beyond the
  torque-rate limit (controller_torque_discontinuity), a torque beyond the drive's (tau_J_range_violation), a velocity
  command stepping beyond the acceleration limit (joint_motion_generator_acceleration_discontinuity) or beyond the
  velocity limit (joint_motion_generator_velocity_limits_violation), a joint beyond its range
  (joint_position_limits_violation), a contact force or an external joint torque above SetCollisionBehavior's upper
  thresholds (cartesian_reflex, joint_reflex);
- the command success rate over the last 100 cycles in every state; SetCollisionBehavior, SetJointImpedance,
  SetCartesianImpedance, SetEEToK, SetNEToEE and SetLoad are checked and kept (the collision thresholds and the load
  act), GetRobotModel returns the FR3's URDF.

realtime: the robot is the clock (a cycle every millisecond of wall time); lockstep: a cycle per command answering
the latest state, or after ``lockstep_timeout_s`` without one (a missed cycle); while the arm stands, and in a motion
until its first command, a cycle every millisecond.
"""

from __future__ import annotations

import select
import socket
import struct
import time
from collections import deque
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from gac_runtime.common.config import ConfigValueError
from gac_runtime.common.log import get_logger
from gac_runtime.core import geometry as G
from gac_runtime.common.signals import stop_signals
from gac_runtime.core.limits import StreamCheck
from gac_runtime.emulator.controller import EmulatedController
from gac_runtime.transport import fci as F
from gac_runtime.transport.protocol import Command, CommandFlags, StatusBits, TorqueCommand

log = get_logger(__name__)

URDF_PATH = Path(__file__).resolve().parents[1] / "model" / "fr3" / "fr3.urdf"
# the reflexes a command that broke the limits raises (counted as "commands beyond the limits" in the summary)
_COMMAND_REFLEXES = ("controller_torque_discontinuity", "tau_J_range_violation",
                     "joint_motion_generator_velocity_limits_violation", "joint_motion_generator_acceleration_discontinuity")
MISSED_FOR_REFLEX = 20  # commands missed in a row before the communication reflex (libfranka's docs)
SUCCESS_WINDOW = 100  # control_command_success_rate: over the last 100 commands
START_CYCLES = 100  # a motion's first cycles: what is missed there (a start-up cost) is counted apart too
# libfranka's examples' collision thresholds (torques N m, forces N / N m): the emulated robot's until a client sets its own
DEFAULT_TORQUE_THRESHOLDS = (20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0)
DEFAULT_FORCE_THRESHOLDS = (20.0, 20.0, 20.0, 25.0, 25.0, 25.0)


@dataclass(frozen=True)
class FciEmulatorConfig:
    """emulator.yaml's fci: section."""

    lockstep_timeout_s: float = 1.0  # lockstep: a cycle without a command after this long (a missed one)
    urdf: str | None = None  # what GetRobotModel returns; None: the FR3's, shipped beside its MJCF
    # commands missed in a row before the communication reflex: 20 on a real FR3 (libfranka's docs); more only to ride
    # out a loaded host's pauses (gac demo --link-timeout-ms), never on a benchmark of the 1 kHz loop
    missed_for_reflex: int = MISSED_FOR_REFLEX

    def __post_init__(self):
        if self.missed_for_reflex < 1:
            raise ConfigValueError("missed_for_reflex", f"must be >= 1, got {self.missed_for_reflex}")
        if not self.lockstep_timeout_s > 0:
            raise ConfigValueError("lockstep_timeout_s", "must be > 0")


class FciServer:
    """One client at a time, as the robot takes one; its sessions are its connections."""

    def __init__(self, torque_ctl: EmulatedController, velocity_ctl: EmulatedController, host: str = "127.0.0.1",
                 mode: str = "realtime", cfg: FciEmulatorConfig = FciEmulatorConfig(), port: int = F.COMMAND_PORT,
                 netft=None):
        if torque_ctl.robot.dof != F.DOF:
            raise ValueError(f"FCI carries {F.DOF} joints, {torque_ctl.robot.name} has {torque_ctl.robot.dof}")
        self.ctl = {"torque": torque_ctl, "velocity": velocity_ctl}
        self.active = velocity_ctl  # idle: the joint impedance holds the arm
        self.netft = netft  # an emulated Net F/T box beside the arm (gac emulator --ft rdt), or None
        if netft is not None:  # it reads the sensor of whichever twin holds the arm now
            netft.reading = lambda: self.active.last_wrench
        self.mode, self.cfg = mode, cfg
        self.urdf = Path(cfg.urdf or URDF_PATH).read_bytes()
        self.tcp = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.tcp.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a restarted emulator binds at once
        self.tcp.bind((host, port))  # a port in use raises OSError here ("cannot bind")
        self.tcp.listen(2)
        self.address = self.tcp.getsockname()
        self.scheme, self.cycle_s = "fci", 0.001
        self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.udp.bind((host, 0))
        self.udp.setblocking(False)
        self.client: socket.socket | None = None
        self.client_udp: tuple[str, int] | None = None
        self._rx = bytearray()
        self.message_id = 0
        self.robot_mode = F.RobotMode.IDLE
        self.motion: tuple[int, str] | None = None  # (the Move's command_id, "torque" | "velocity")
        self.controller_mode, self.mg_mode = F.ControllerMode.JOINT_IMPEDANCE, F.MotionGeneratorMode.IDLE
        self.errors = [False] * F.N_ERRORS
        self.reflex_reason = [False] * F.N_ERRORS
        self.taken: deque[bool] = deque(maxlen=SUCCESS_WINDOW)
        self.missed_in_row = self.missed_in_row_before = 0
        self.torque_thresholds = np.array(DEFAULT_TORQUE_THRESHOLDS)
        self.force_thresholds = np.array(DEFAULT_FORCE_THRESHOLDS)
        self.NE_T_EE, self.EE_T_K = np.eye(4), np.eye(4)
        self.load = (0.0, (0.0, 0.0, 0.0), (0.0,) * 9)
        self.joint_impedance = (3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0)
        self.counters = {"sessions": 0, "cycles": 0, "commands": 0, "commands_valid": 0, "commands_stale": 0,
                         "cycles_missed": 0, "cycles_missed_at_start": 0, "bad_packets": 0, "reflexes": 0, "moves": 0, "refused_connects": 0,
                         "recoveries": 0, "cycles_late": 0}  # cycles_late: this process behind its own 1 ms clock
        self.reflexes: dict[str, int] = {}
        self._pending: F.RobotCommand | None = None
        self._commanded = False  # the motion has had a valid command (lockstep: till then the clock is the robot's)
        self._prepared: bytes | None = None  # the next cycle's state, computed at the end of this one
        self._contact: np.ndarray | None = None  # this cycle's contact wrench at the sensor (sensor axes)
        self._zero7 = np.zeros(F.DOF)
        nv = torque_ctl.physics.model.nv
        self._jacp, self._jacr = np.zeros((3, nv)), np.zeros((3, nv))
        self._frames_changed = True
        self._stop = False
        self._state = F.RobotState(0)
        self._tau_last = np.zeros(F.DOF)
        drive = torque_ctl.torque_drive  # the drive's range and its step in a cycle, for every torque command
        self._tau_max, self._tau_step = np.array(drive.tau_max) * (1 + 1e-9), np.array(drive.tau_rate_max) * 1e-3
        self._stream = StreamCheck(velocity_ctl.robot.joint_limits(), 0.001)  # the joint-velocity generator's limits

    def request_stop(self, *_):
        self._stop = True

    # ------------------------------------------------------------------ TCP
    def _accept(self) -> None:
        conn, addr = self.tcp.accept()
        if self.client is not None:  # the robot serves one client
            self.counters["refused_connects"] += 1
            log.warning("fci_second_client_refused", address=f"{addr[0]}:{addr[1]}")
            conn.close()
            return
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.client, self._rx = conn, bytearray()
        self._peer = addr

    def _drop_client(self, why: str) -> None:
        log.info("fci_client_gone", why=why, cycles=self.counters["cycles"])
        if self.client is not None:
            self.client.close()
        self.client = self.client_udp = None
        if self.motion is not None:  # a client gone mid-motion: the robot stops the motion (a reflex)
            self._reflex("communication_constraints_violation", answer=False)
        self._end_motion()
        self.active.end_session()

    def _read_tcp(self) -> None:
        try:
            data = self.client.recv(65536)
        except OSError as e:
            return self._drop_client(f"recv: {e.strerror}")
        if not data:
            return self._drop_client("closed")
        self._rx += data
        while len(self._rx) >= F.HEADER_SIZE:
            try:
                h = F.decode_header(bytes(self._rx[:F.HEADER_SIZE]))
            except F.PacketLengthError:
                return
            except Exception as e:  # noqa: BLE001 - a header that does not read ends the connection, as libfranka would
                self.counters["bad_packets"] += 1
                return self._drop_client(f"bad header: {e}")
            if len(self._rx) < h.size:
                return
            payload, self._rx = bytes(self._rx[F.HEADER_SIZE:h.size]), self._rx[h.size:]
            try:
                req = F.decode_request(h, payload)
            except Exception as e:  # noqa: BLE001 - a request that does not read: refused, counted
                self.counters["bad_packets"] += 1
                log.warning("fci_bad_request", command=h.command, error=str(e))
                if h.command in F.Command._value2member_map_ and h.command != F.Command.CONNECT:
                    refused = F.MoveStatus.INVALID_ARGUMENT_REJECTED if h.command == F.Command.MOVE \
                        else F.GetterSetterStatus.INVALID_ARGUMENT_REJECTED
                    self._send(F.encode_status_response(F.Command(h.command), h.command_id, refused))
                continue
            self._handle(h, req)

    def _send(self, data: bytes) -> None:
        if self.client is not None:
            try:
                self.client.sendall(data)
            except OSError as e:
                self._drop_client(f"send: {e.strerror}")

    def _handle(self, h: F.Header, req) -> None:
        cid = h.command_id
        if isinstance(req, F.ConnectRequest):
            if req.version != F.VERSION:
                log.warning("fci_version_mismatch", client=req.version, robot=F.VERSION)
                self._send(F.encode_connect_response(cid, F.ConnectStatus.INCOMPATIBLE_LIBRARY_VERSION))
                return self._drop_client(f"version {req.version}")
            self.client_udp = (self._peer[0], req.udp_port)
            self._send(F.encode_connect_response(cid, F.ConnectStatus.SUCCESS))
            self.counters["sessions"] += 1
            self._new_session()
            return
        if self.client_udp is None:
            return self._drop_client(f"{F.Command(h.command).name} before Connect")
        if isinstance(req, F.MoveRequest):
            return self._move(cid, req)
        cmd, v = req.command, req.values
        ok = F.GetterSetterStatus.SUCCESS
        if cmd == F.Command.GET_ROBOT_MODEL:
            return self._send(F.encode_status_response(cmd, cid, ok, self.urdf))
        if cmd == F.Command.STOP_MOVE:
            if self.motion is not None:
                self._send(F.encode_status_response(F.Command.MOVE, self.motion[0], F.MoveStatus.PREEMPTED))
                self._end_motion()
            return self._send(F.encode_status_response(cmd, cid, ok))
        if cmd == F.Command.AUTOMATIC_ERROR_RECOVERY:
            if self.robot_mode == F.RobotMode.REFLEX:
                self.errors = [False] * F.N_ERRORS
                self.robot_mode = F.RobotMode.IDLE
                self.counters["recoveries"] += 1
                self._hold()
                log.info("fci_error_recovery")
            return self._send(F.encode_status_response(cmd, cid, ok))
        if self.motion is not None and cmd != F.Command.SET_LOAD:  # settings wait for the robot to stand
            return self._send(F.encode_status_response(cmd, cid, F.GetterSetterStatus.COMMAND_NOT_POSSIBLE_REJECTED))
        if cmd == F.Command.SET_COLLISION_BEHAVIOR:
            a = np.array(v)
            if (a < 0).any():
                return self._send(F.encode_status_response(cmd, cid, F.GetterSetterStatus.INVALID_ARGUMENT_REJECTED))
            # upper thresholds of the nominal phase: torques 21..27, forces 46..51
            self.torque_thresholds, self.force_thresholds = a[21:28], a[46:52]
        elif cmd == F.Command.SET_JOINT_IMPEDANCE:
            self.joint_impedance = v
        elif cmd == F.Command.SET_EE_TO_K:
            self.EE_T_K = np.array(v).reshape(4, 4).T
            self._frames_changed = True
        elif cmd == F.Command.SET_NE_TO_EE:
            self.NE_T_EE = np.array(v).reshape(4, 4).T
            self._frames_changed = True
        elif cmd == F.Command.SET_LOAD:
            if v[0] < 0:
                return self._send(F.encode_status_response(cmd, cid, F.GetterSetterStatus.INVALID_ARGUMENT_REJECTED))
            self.load = (v[0], v[1:4], v[4:13])
            self._frames_changed = True
            for c in self.ctl.values():  # the torque drive holds it against gravity from now on
                c.extra_load = (float(v[0]), np.array(v[1:4]))
        self._send(F.encode_status_response(cmd, cid, ok))

    # ------------------------------------------------------------------ motions
    def _new_session(self) -> None:
        """A client connected: the arm at a start pose drawn for this session, held by the joint impedance."""
        ctl = self.ctl["velocity"]
        ctl.start_session(arm_watchdog_on_first_command=True)
        self._prepared = None  # the last session's arm is not this one's
        ctl.watchdog_armed = False
        self.active = ctl
        self.robot_mode = F.RobotMode.IDLE if not any(self.errors) else F.RobotMode.REFLEX
        self.taken.clear()

    def _move(self, cid: int, req: F.MoveRequest) -> None:
        self.counters["moves"] += 1
        if self.robot_mode == F.RobotMode.REFLEX:
            return self._send(F.encode_status_response(F.Command.MOVE, cid,
                                                       F.MoveStatus.COMMAND_REJECTED_DUE_TO_ACTIVATED_SAFETY_FUNCTIONS))
        if self.motion is not None:
            return self._send(F.encode_status_response(F.Command.MOVE, cid, F.MoveStatus.COMMAND_NOT_POSSIBLE_REJECTED))
        modes = (req.controller_mode, req.motion_generator_mode)
        if modes == (F.MoveControllerMode.EXTERNAL_CONTROLLER, F.MoveMotionGeneratorMode.NONE):
            kind = "torque"
            self.controller_mode, self.mg_mode = F.ControllerMode.EXTERNAL_CONTROLLER, F.MotionGeneratorMode.NONE
        elif modes == (F.MoveControllerMode.JOINT_IMPEDANCE, F.MoveMotionGeneratorMode.JOINT_VELOCITY):
            kind = "velocity"
            self.controller_mode, self.mg_mode = F.ControllerMode.JOINT_IMPEDANCE, F.MotionGeneratorMode.JOINT_VELOCITY
        else:  # position and Cartesian generators are not emulated
            log.warning("fci_move_not_emulated", controller=req.controller_mode.name,
                        generator=req.motion_generator_mode.name)
            return self._send(F.encode_status_response(F.Command.MOVE, cid, F.MoveStatus.COMMAND_NOT_POSSIBLE_REJECTED))
        src, dst = self.active, self.ctl[kind]
        q, qdot = src.physics.q, src.physics.qdot
        if dst is not src:
            dst.start_session(q0=q)
            dst.physics.reset(q, qdot)
        dst.watchdog_armed = True
        dst.consecutive_missing = 0
        dst.qdot_cmd = np.zeros(F.DOF)
        self.active = dst
        self._tau_last = np.zeros(F.DOF)
        self._stream.reset()
        self.motion = (cid, kind)
        self._commanded = False
        self._motion_cycles = 0
        self.robot_mode = F.RobotMode.MOVE
        self._prepared = None  # the next state shows the motion
        self.missed_in_row = 0
        self.taken.clear()
        log.info("fci_move", kind=kind, command_id=cid)
        self._send(F.encode_status_response(F.Command.MOVE, cid, F.MoveStatus.MOTION_STARTED))

    def _end_motion(self, status: F.MoveStatus | None = None) -> None:
        if self.motion is not None and status is not None:
            self._send(F.encode_status_response(F.Command.MOVE, self.motion[0], status))
        self.motion = None
        self.controller_mode, self.mg_mode = F.ControllerMode.JOINT_IMPEDANCE, F.MotionGeneratorMode.IDLE
        if self.robot_mode == F.RobotMode.MOVE:
            self.robot_mode = F.RobotMode.IDLE
        self._hold()

    def _hold(self) -> None:
        """The arm stands: the velocity controller's joint impedance holds it where it is (the next state says so:
        the one prepared before is dropped)."""
        self._prepared = None
        src, dst = self.active, self.ctl["velocity"]
        if src is not dst:
            q = src.physics.q
            dst.start_session(q0=q)
        dst.watchdog_armed = False
        dst.qdot_cmd = np.zeros(F.DOF)
        self.active = dst

    def _reflex(self, error: str, answer: bool = True) -> None:
        i = F.ERROR_INDEX[error]
        self.errors[i] = True
        self.reflex_reason = [False] * F.N_ERRORS
        self.reflex_reason[i] = True
        self.counters["reflexes"] += 1
        self.reflexes[error] = self.reflexes.get(error, 0) + 1
        log.warning("fci_reflex", error=error, cycle=self.counters["cycles"],
                    success_rate=round(self.success_rate(), 3))
        if self.motion is not None and answer:
            self._send(F.encode_status_response(F.Command.MOVE, self.motion[0], F.MoveStatus.REFLEX_ABORTED))
        self.motion = None
        self.controller_mode, self.mg_mode = F.ControllerMode.JOINT_IMPEDANCE, F.MotionGeneratorMode.IDLE
        self.robot_mode = F.RobotMode.REFLEX
        self._hold()

    def success_rate(self) -> float:
        return sum(self.taken) / len(self.taken) if self.taken else 0.0

    # ------------------------------------------------------------------ one cycle
    def _read_udp(self) -> None:
        while True:
            try:
                data, addr = self.udp.recvfrom(2048)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            c = F.try_decode_command(data)
            if isinstance(c, Exception):
                self.counters["bad_packets"] += 1
                continue
            self.counters["commands"] += 1
            if self._pending is None or c.message_id >= self._pending.message_id:
                self._pending = c

    def _cycle(self) -> None:
        """One millisecond: the command answering the last state (or none) taken, the state computed in the last cycle
        sent at once (the client has the whole cycle to answer it, as on the robot, whose state leaves at the cycle's
        start), then the command applied, the physics, the checks, and the next cycle's state computed."""
        c, self._pending = self._pending, None
        valid = c is not None and c.message_id == self.message_id  # it answers the state sent last
        self._transmit()
        ctl = self.active
        command = None
        if self.motion is not None:
            kind = self.motion[1]
            self.missed_in_row_before = self.missed_in_row
            if c is not None and not valid:
                self.counters["commands_stale"] += 1
            self.taken.append(valid)
            self._motion_cycles += 1
            if valid:
                self.counters["commands_valid"] += 1
                self.missed_in_row = 0
                self._commanded = True
            else:
                self.counters["cycles_missed"] += 1
                if self._motion_cycles <= START_CYCLES:
                    self.counters["cycles_missed_at_start"] += 1
                self.missed_in_row += 1
            if self.missed_in_row >= self.cfg.missed_for_reflex:
                self._reflex("communication_constraints_violation")
            elif valid:
                finished = c.torque_command_finished if kind == "torque" else c.motion_generation_finished
                if kind == "torque":
                    why = self._check_torque(np.array(c.tau_J_d), self.missed_in_row_before + 1)
                    command = TorqueCommand(ctl.seq, CommandFlags(0), c.tau_J_d)
                else:
                    why = self._check_velocity(c.dq_c, self.missed_in_row_before)
                    command = Command(ctl.seq, CommandFlags(0), c.dq_c)
                if why is not None:
                    self._reflex(why)
                    command = None
                elif finished:
                    self._end_motion(F.MoveStatus.SUCCESS)
        ctl = self.active  # (a reflex or the motion's end handed the arm to the joint impedance: it stands)
        if command is not None and ctl.torque_driven == isinstance(command, TorqueCommand):
            ctl.advance(command)
        else:
            ctl.consecutive_missing = 0  # the emulated controller's own watchdog is FCI's reflex above
            ctl.advance(None)
        self._after_physics(ctl)
        self.counters["cycles"] += 1
        self._prepared = self._encode_state(self.active)
        if self.netft is not None:
            self.netft.publish()

    def _check_torque(self, tau: np.ndarray, cycles: int) -> str | None:
        """The drive's torque range, and its rate over the ``cycles`` since the last command taken (a missed command
        leaves the torque where it was: the next may change it by that many cycles' worth)."""
        if (np.abs(tau) > self._tau_max).any():
            return "tau_J_range_violation"
        step = np.abs(tau - self._tau_last) / (self._tau_step * cycles)
        if (step > 1 + 1e-6).any():
            j = int(np.argmax(step))
            log.warning("fci_torque_step", joint=j + 1, step_nm=round(float(tau[j] - self._tau_last[j]), 4),
                        allowed_nm=round(float(self._tau_step[j] * cycles), 4), cycles=cycles)
            return "controller_torque_discontinuity"
        self._tau_last = tau
        return None

    def _check_velocity(self, dq_c, missed: int) -> str | None:
        """The joint-velocity generator's stream: a velocity beyond the limits, or a step in it beyond the acceleration
        (or jerk) limits over the cycles since the last command taken (a missed command is extrapolated over)."""
        broke = self._stream.feed(dq_c, missed + 1)
        if broke is None:
            return None
        log.warning("fci_velocity_stream", detail=broke)
        return "joint_motion_generator_velocity_limits_violation" if " velocity " in broke \
            else "joint_motion_generator_acceleration_discontinuity"

    def _after_physics(self, ctl: EmulatedController) -> None:
        """What the arm's own state stops for, as FCI's reflexes: a joint beyond its range, the collision thresholds."""
        self._contact = None
        if self.motion is None:
            return
        if ctl.bits & StatusBits.ERROR:
            return self._reflex("joint_position_limits_violation")
        self._contact = W = ctl.contact_wrench()
        if (np.abs(W[:3]) > self.force_thresholds[:3]).any() or (np.abs(W[3:]) > self.force_thresholds[3:]).any():
            log.warning("fci_collision", wrench=np.round(W, 2).tolist(), thresholds=self.force_thresholds.tolist())
            return self._reflex("cartesian_reflex")
        tau_ext = self._tau_ext(ctl)
        if (np.abs(tau_ext) > self.torque_thresholds).any():
            log.warning("fci_collision", tau_ext=np.round(tau_ext, 2).tolist(), thresholds=self.torque_thresholds.tolist())
            return self._reflex("joint_reflex")

    def _tau_ext(self, ctl: EmulatedController) -> np.ndarray:
        """The joint torques the contact exerts: its wrench at the sensor through the sensor's Jacobian (only the peg
        touches anything; joint-limit constraints are not external)."""
        ph = ctl.physics
        W = self._contact if self._contact is not None else ctl.contact_wrench()
        R = ph.data.site_xmat[ph.ft_site].reshape(3, 3)
        mujoco.mj_jacSite(ph.model, ph.data, self._jacp, self._jacr, ph.ft_site)
        return self._jacp[:, ph.dof_adr].T @ (R @ W[:3]) + self._jacr[:, ph.dof_adr].T @ (R @ W[3:])

    def _transmit(self) -> None:
        """The state prepared for this cycle (computed now when there is none), under the next message_id."""
        if self.client_udp is None:
            return
        data = self._prepared if self._prepared is not None else self._encode_state(self.active)
        self._prepared = None
        self.message_id += 1
        try:
            self.udp.sendto(struct.pack("<Q", self.message_id) + data[8:], self.client_udp)
        except OSError:
            pass

    def _encode_state(self, ctl: EmulatedController) -> bytes:
        """The arm as it is now, in FCI's state (its message_id set when it is sent)."""
        ph = ctl.physics
        s = self._state
        s.message_id = 0
        q, dq = ph.q_view, ph.qdot_view
        g_EE = ph.site_pose(ph.flange_site) @ self.NE_T_EE  # F_T_NE = I: no end effector in Desk beyond the sensor
        O_T_EE = F.column_major(g_EE)
        for name, v in (("q", q), ("q_d", q), ("dq", dq), ("theta", q), ("dtheta", dq), ("O_T_EE", O_T_EE),
                        ("O_T_EE_d", O_T_EE), ("O_T_EE_c", O_T_EE), ("tau_J", ph.data.qfrc_actuator[ph.dof_adr]),
                        ("tau_J_d", ctl.tau_cmd if ctl.torque_driven and ctl.tau_cmd is not None else self._zero7),
                        ("tau_ext_hat_filtered", self._tau_ext(ctl))):
            s.set(name, v)
        if self._frames_changed:  # the frames and the load change only with their Set* commands
            s.set("F_T_EE", F.column_major(self.NE_T_EE))
            s.set("F_T_NE", F.column_major(np.eye(4)))
            s.set("NE_T_EE", F.column_major(self.NE_T_EE))
            s.set("EE_T_K", F.column_major(self.EE_T_K))
            m, com, inertia = self.load
            s.set("m_load", [m])
            s.set("F_x_Cload", com)
            s.set("I_load", inertia)
            s.set("O_ddP_O", [0.0, 0.0, -9.81])
            self._frames_changed = False
        # the external wrench on the stiffness frame K (K_F_ext_hat_K, K's axes; O_F_ext_hat_K: base axes), from the
        # contact's wrench at the sensor (this cycle's, kept by _after_physics)
        W_s = self._contact if self._contact is not None else ctl.contact_wrench()
        g_K = g_EE @ self.EE_T_K
        # the wrench moved from the sensor frame to K, as the F/T processing moves one to the tool (Ad^T)
        W_K = G.adjoint(G.se3_inverse(ph.site_pose(ph.ft_site), check=False) @ g_K, check=False).T @ W_s
        s.set("K_F_ext_hat_K", W_K)
        R = g_K[:3, :3]
        s.set("O_F_ext_hat_K", np.concatenate((R @ W_K[:3], R @ W_K[3:])))
        s.motion_generator_mode = int(self.mg_mode)
        s.controller_mode = int(self.controller_mode)
        s.errors = tuple(self.errors)
        s.reflex_reason = tuple(self.reflex_reason)
        s.robot_mode = int(self.robot_mode)
        s.control_command_success_rate = self.success_rate() if self.motion is not None else 0.0
        return F.encode_state(s)

    # ------------------------------------------------------------------ the loop
    def _own_clock(self) -> bool:
        """Lockstep: the robot keeps its own 1 ms clock while the arm stands and, in a motion, until its first command
        (libfranka reads states until one shows the motion running, and answers only the one after)."""
        return self.motion is None or not self._commanded

    def serve(self, max_sessions: int | None = None, max_duration_s: float | None = None) -> dict:
        t_end = None if max_duration_s is None else time.monotonic() + max_duration_s
        period = 1e-3
        next_t = time.monotonic()
        last_cycle = next_t
        with stop_signals(self.request_stop):
            while not self._stop:
                now = time.monotonic()
                if t_end is not None and now >= t_end:
                    break
                if max_sessions is not None and self.counters["sessions"] >= max_sessions and self.client is None:
                    break
                if self.client_udp is not None and self.mode == "realtime" and now >= next_t:
                    if now - next_t > 0.5 * period:
                        self.counters["cycles_late"] += 1
                    self._cycle()
                    next_t += period
                    if next_t <= now:  # this process was late (a busy host): the lost cycles are skipped, never
                        next_t = now + period  # sent in a burst the client could not answer (missed commands)
                    # no straight next cycle: the sockets are polled first (at once when behind), or a robot behind its
                    # clock would not read the TCP requests (a Move, a stop) for as long as it stayed behind
                if self.client_udp is not None and self.mode == "lockstep":
                    due = self._pending is not None and self._pending.message_id == self.message_id
                    if due or (self._own_clock() and now - last_cycle >= period) or \
                            now - last_cycle >= self.cfg.lockstep_timeout_s:
                        self._cycle()
                        last_cycle = time.monotonic()
                        continue
                socks = [self.tcp, self.udp] + ([self.client] if self.client is not None else []) + \
                    ([self.netft.sock] if self.netft is not None else [])
                wait = max(0.0, next_t - time.monotonic()) if self.client_udp is not None else 0.05
                if self.mode == "lockstep" and self.client_udp is not None:
                    wait = period if self._own_clock() else self.cfg.lockstep_timeout_s
                if wait > 0.0003 or self.client_udp is None or self.mode == "lockstep":
                    r, _, _ = select.select(socks, [], [], max(0.0, wait - 0.0002) if self.mode == "realtime" else wait)
                else:
                    r, _, _ = select.select(socks, [], [], 0)
                if self.tcp in r:
                    self._accept()
                if self.client is not None and self.client in r:
                    self._read_tcp()
                if self.udp in r:
                    self._read_udp()
                if self.netft is not None and self.netft.sock in r:
                    self.netft.poll()
        if self.client is not None:
            self._drop_client("emulator stopping")
        self.tcp.close()
        self.udp.close()
        if self.netft is not None:
            self.netft.close()
        c, r = self.counters, self.reflexes
        collisions = r.get("cartesian_reflex", 0) + r.get("joint_reflex", 0)
        comm = r.get("communication_constraints_violation", 0)
        return {"fci": dict(c), "reflexes_by_error": dict(r), "success_rate": self.success_rate(),
                "sessions_done": c["sessions"], "rx": {"ProtocolError": c["bad_packets"]},
                "controller": {"cycles": c["cycles"], "commands_valid": c["commands_valid"],
                               "commands_stale": c["commands_stale"], "cycles_missed": c["cycles_missed"],
                               "watchdog_stops": comm, "protective_stops": collisions,
                               "error_stops": c["reflexes"] - comm - collisions,
                               "limit_violations": sum(v for k, v in r.items() if k in _COMMAND_REFLEXES),
                               "peak_force_n": max(a.counters.peak_force_n for a in self.ctl.values())},
                "protocol": "franka",
                "arms": {k: a.counters.as_dict() for k, a in self.ctl.items()},
                **({"netft": dict(self.netft.rx)} if self.netft is not None else {})}


def serve_fci(controller: EmulatedController, cfg, netft=None, viewer: bool = False) -> FciServer:
    """FCI's side of `gac emulator --robot fr3 --protocol franka` (robots/registry.py names it): the given controller
    and its twin of the other actuation, at 1 kHz; TCP 1337 on --host (libfranka always connects there)."""
    emu = replace(controller.cfg, cycle_s=0.001, physics_timestep_s=min(controller.cfg.physics_timestep_s, 0.001),
                  watchdog_cycles=10 ** 9, refuse_beyond_limits=False)  # FCI's reflexes are this server's
    twins = {a: EmulatedController(controller.robot, replace(emu, actuation=a), controller.task, seed=controller.seed)
             for a in ("torque", "velocity")}
    for twin in twins.values():
        twin.check_commands = False  # FCI's reflexes check every command (FciServer._check_*)
    return FciServer(twins["torque"], twins["velocity"], cfg.server.host, cfg.server.mode, cfg.fci, netft=netft)

