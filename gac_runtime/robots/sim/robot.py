"""``SimRobot``: the ``Robot`` interface over an in-process ``EmulatedController`` (lockstep).

The emulator's cycle is the control period (``dt``); an emulator with ``actuation: torque`` takes joint torques."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from gac_runtime.control.task import Task
from gac_runtime.core.limits import TorqueLimiter
from gac_runtime.emulator.controller import EmulatedController
from gac_runtime.model.description import RobotDescription
from gac_runtime.robots.base import Robot, RobotError, RobotState, WrenchSource
from gac_runtime.robots.sim.config import SimRobotConfig
from gac_runtime.transport.protocol import Command, CommandFlags, TorqueCommand, robot_state, robot_status


class SimRobot(Robot):
    """Each ``send_velocity`` advances the emulated robot by one cycle; ``read_state`` returns the new status."""

    clocked = False

    def __init__(self, robot: RobotDescription, cfg: SimRobotConfig = SimRobotConfig(), task: Task | None = None, flange_T_tool=None,
                 *, limits=None, dt=None):
        super().__init__(robot.qdot_max, limits, dt)
        emu = cfg.emulator
        if dt is not None and abs(emu.cycle_s - dt) > 1e-12:  # one command per control tick: the emulator's cycle is it
            emu = replace(emu, cycle_s=dt, physics_timestep_s=min(emu.physics_timestep_s, dt))
        self.controller = EmulatedController(robot, emu, task, seed=cfg.seed, flange_T_tool=flange_T_tool)
        self.actuations = (emu.actuation,)
        if emu.actuation == "torque":
            tq = self.controller.torque_drive
            self.torque_limiter = TorqueLimiter(tq.tau_max, tq.tau_rate_max, emu.cycle_s)
            self.mode = "torque"
        self._connected = False
        self._pending = False  # a cycle ran since the last state was read

    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self, timeout_s: float = 2.0) -> RobotState:
        self._pending = False
        status = self.controller.start_session()
        self._connected = True
        self._start_stream()
        return self._deliver(robot_state(status, time.perf_counter_ns()))

    def _read_state(self, timeout_s: float = 0.0, due_ns: int | None = None, spin_s: float = 0.0003) -> RobotState | None:
        if not self._connected:
            raise RobotError("read_state: not connected")
        if not self._pending:
            return None
        self._pending = False
        # the controller's reading as ``robot_state`` makes it of its STATUS, without the packet's tuples between (its
        # last_wrench is a new array each cycle, replaced, never written into: handed over as it is)
        c = self.controller
        ph = c.physics
        return RobotState(seq=c.seq, time_s=c.time_us * 1e-6, status=robot_status(c.bits, c.error), q=ph.q, qdot=ph.qdot,
                          wrench=c.last_wrench, received_ns=time.perf_counter_ns(), wrench_source=WrenchSource.ROBOT,
                          cmd_missed=c.session_missed, cmd_stale=c.session_stale)

    def _send(self, seq: int, qdot: np.ndarray, last: bool) -> None:
        flags = CommandFlags.LAST if last else CommandFlags(0)
        self.controller.advance(Command(seq, flags, qdot.copy()))  # (a copy: the stream check keeps the command)
        self._pending = True

    def _send_torque(self, seq: int, tau: np.ndarray, last: bool) -> None:
        flags = CommandFlags.LAST if last else CommandFlags(0)
        self.controller.advance(TorqueCommand(seq, flags, tau))  # (the controller copies what it applies)
        self._pending = True

    def _finish(self) -> None:
        if not self._connected:
            return
        c = self.controller
        if c.active:
            if self.mode == "torque":  # the last torque, flagged last: the robot's brake takes the arm
                last = self._last_sent if self._last_sent is not self._zero else c.brake_torque()
                self._send_torque(c.seq, np.asarray(last, dtype=float), True)
            else:
                self._send(c.seq, np.zeros(self.qdot_max.shape), True)
            for _ in range(1000):  # let the controlled stop finish: the session ends, or a latched stop stands still
                if not c.active or c.stopped_at_rest():
                    break
                c.cycle(None)
            c.end_session()

    def disconnect(self) -> None:
        self._connected = False

    def counters(self) -> dict[str, int]:
        return {**self.controller.counters.as_dict(), **super().counters()}

    def episode_info(self) -> dict:
        return {"seed": self.controller.seed, "robot_episode": self.controller.episode}


def build(ctx) -> SimRobot:
    """The in-process link for the registry (robots/registry.py)."""
    from gac_runtime.model.registry import get_robot

    desc = get_robot(ctx.robot.model)
    flange_T_tool = None if ctx.robot.tool is None else ctx.robot.tool.matrix()
    return SimRobot(desc, ctx.settings, ctx.task, flange_T_tool, limits=desc.joint_limits(ctx.joint_speed_scale),
                    dt=ctx.period_s)
