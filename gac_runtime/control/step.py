"""One control tick, as a pipeline of named, timed sections: kinematics -> task -> F/T -> gains -> law -> safety.

No sockets, no clocks of its own: the loop (gac_runtime.runtime.loop) hands it a ``RobotState``, the control
time t and the wall time for the gain channel's timeouts, sends what it returns and records it. Like
franka_ros's ``update()``: pure per-tick compute under comment headers, safety a named step. These sections are the
reference; with ``controller.compiled_tick`` the same tick runs as one compiled call (``compile_tick``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gac_runtime.common.log import get_logger
from gac_runtime.common.timing import KERNELS_COMPILING, SectionTimer, notice_if_slow
from gac_runtime.control.arbiter import GainArbiter
from gac_runtime.control.compiled import CompiledTick
from gac_runtime.control.ft import FtProcessor
from gac_runtime.control.gain_source import GainSource
from gac_runtime.control.monitor import TaskMonitor
from gac_runtime.control.safety import Safety
from gac_runtime.control.stop import StopReason
from gac_runtime.control.task import Task
from gac_runtime.core import geometry as G
from gac_runtime.core import kernels as K
from gac_runtime.core.laws import AdmittanceLaw, ImpedanceLaw
from gac_runtime.core.redundancy import NullSpace
from gac_runtime.model.kinematics import Kinematics
from gac_runtime.model.state import RobotState

log = get_logger(__name__)

# the sections of one tick, in order; the loop times the last two (sending, recording + telemetry)
SECTIONS = ("kinematics", "task", "ft", "gains", "law", "safety", "send", "record")
KINEMATICS, TASK, FT, GAINS, LAW, SAFETY, SEND, RECORD = range(len(SECTIONS))


class RehearsalCut(Exception):
    """A status came in during a rehearsal: the rehearsal stops where it is, the tick it warmed for is due now."""


@dataclass(slots=True)
class TickResult:
    """What one control tick computed (one instance, rewritten every tick)."""

    depth: float = 0.0  # tool tip along the hole axis, m (> 0 inside)
    lateral: float = 0.0  # tool tip off the hole axis, m
    T_e: np.ndarray | None = None  # external wrench on the tool, tool axes
    force: float = 0.0  # |T_e force|, N
    e_G: np.ndarray | None = None
    k: np.ndarray | None = None  # applied stiffness [K_p; K_R] diagonals
    d: np.ndarray | None = None  # applied damping diagonal
    qdot: np.ndarray | None = None  # the joint-velocity command, rad/s (before the robot link's own limits)
    tau: np.ndarray | None = None  # a torque law's joint torques, N m, gravity included unless the robot compensates it
    law_scale: float = 1.0  # the law's joint-speed scaling (1: none)
    stop: StopReason | None = None  # the episode ends at this tick
    message: str = ""


class ControlStep:
    """Computes a tick's command from the robot state; owns nothing but references to the tick's parts."""

    def __init__(self, kin: Kinematics, ft: FtProcessor, source: GainSource, arbiter: GainArbiter, law: AdmittanceLaw | ImpedanceLaw,
                 safety: Safety, monitor: TaskMonitor, task: Task, timer: SectionTimer, null_space: NullSpace | None = None):
        self.kin, self.ft, self.source, self.arbiter, self.law = kin, ft, source, arbiter, law
        self.null_space = null_space  # a redundant arm's posture term (None: six joints, nothing to hold)
        # the robot's controller compensates gravity in torque mode (a Franka's): the law adds no G(q)
        self._zero_gravity = np.zeros(kin.robot.dof) if kin.robot.torque.gravity_compensated else None
        self.safety, self.monitor, self.task, self.timer = safety, monitor, task, timer
        self.g_d = task.g_d
        self.g = np.eye(4)
        self.J_b: np.ndarray | None = None
        self.result = TickResult()
        self.peak_force = 0.0
        self._insertion = task.insertion_fast if law.fast else task.insertion  # the fast path: compiled, same numbers
        self.compiled: CompiledTick | None = None  # the tick as one compiled call (``compile_tick``)

    def compile_tick(self) -> str | None:
        """From now on ``control`` (and the kinematics of a control tick) is one compiled call (control.compiled);
        None, or why not."""
        c = CompiledTick.build(self)
        if isinstance(c, str):
            return c
        self.compiled = c
        return None

    def reset(self) -> None:
        """A new episode: the law's twist, the gain source, the F/T bias and filter, the monitor."""
        self.law.reset()
        if self.null_space is not None:
            self.null_space.reset()
        self.source.reset()
        self.ft.reset()
        self.monitor.reset()
        self.peak_force = 0.0
        if self.compiled is not None:
            self.compiled.reset()

    def observe(self, state: RobotState) -> np.ndarray:
        """Kinematics at the measured joints: the tool pose g (every tick with a state, whatever the phase)."""
        self.kin.update(state.q)
        self.g = self.kin.pose()
        self.timer.lap(KINEMATICS)
        return self.g

    def bias_sample(self, state: RobotState) -> str | None:
        """One F/T reading at rest towards the bias (the arm holds still meanwhile); None, or why the sensor changed."""
        return self.ft.add_bias_sample(state.wrench, self.g[:3, :3])

    def control(self, state: RobotState, t: float, now: float) -> TickResult:
        """One tick of the law at control time t (s); ``now`` is the wall clock for the gain channel's timeouts."""
        r, g, timer = self.result, self.g, self.timer
        if self.compiled is not None:  # kinematics to safety in one call, timed as the law's section
            self.compiled.control(state, t, now, r)
            timer.lap(LAW)
            return r
        p = g[:3, 3]

        # --- task: a peg inserted deep enough ends the episode before anything else is computed
        r.depth, r.lateral = self._insertion(g)
        if self.monitor.succeeded(r.depth, r.lateral, t):
            r.stop, r.message = StopReason.SUCCESS, self.monitor.message
            timer.lap(TASK)
            return r
        timer.lap(TASK)

        # --- F/T: bias and tool weight off, wrench moved to the tool point in tool axes
        r.T_e, r.force = self.ft.contact(state.wrench, g)
        if r.force > self.peak_force:
            self.peak_force = r.force
        implausible = self.ft.guard.check(state.wrench, r.T_e, g)  # a sensor that changed under the runtime
        if implausible is not None:
            r.stop, r.message = StopReason.FT_FAULT, f"F/T sensor: {implausible}; decelerating to rest"
            timer.lap(FT)
            return r
        timer.lap(FT)

        # --- gains: the base source reads its error vector; the arbiter bounds, slews and lets UDP override
        if self.law.fast:
            r.e_G = e = np.empty(6)
            K.gcev_into(g, self.g_d, e)
            if self.source.input != "gcev":
                K.cev_into(g, self.g_d, e := np.empty(6))
            s_in = e
        else:
            r.e_G = G.gcev(g, self.g_d, check=False)
            s_in = r.e_G if self.source.input == "gcev" else G.cev(g, self.g_d, check=False)
        r.k, r.d = self.arbiter.step(self.source.stiffness(s_in, t), now)
        timer.lap(GAINS)

        self.J_b = J_b = self.kin.jacobian_body()
        if self.law.actuation == "torque":
            return self._torque(state, r, g, p, J_b)

        # --- law: V(k+1) = V(k) + dt M^-1 (T_e - f - K_d V(k)), qdot_d = J^-1 V(k+1)
        out = self.law.step(g, self.g_d, J_b, r.T_e, r.k, r.d)
        r.law_scale = out.scale
        timer.lap(LAW)

        # --- safety: force and workspace stop the episode; the tool-speed limit scales command and state
        qdot = out.qdot if self.null_space is None else self.null_space.velocity(J_b, state.q, out.qdot)
        verdict = self.safety.check(r.force, p, J_b, qdot)
        if isinstance(verdict, StopReason):
            r.stop, r.message = verdict, self.safety.message
        else:
            r.stop = None
            r.qdot = qdot if verdict >= 1.0 else self.law.rescale(qdot, verdict)
        timer.lap(SAFETY)
        return r

    def _torque(self, state: RobotState, r: TickResult, g: np.ndarray, p: np.ndarray, J_b: np.ndarray) -> TickResult:
        """A torque law's tick from the gains on: T = J^T (-f - K_d V) + G(q); safety on the measured motion."""
        timer = self.timer
        # --- law: the joint torques, gravity from the model (unless the robot compensates it), the posture in the
        # null space of a redundant arm
        gravity = self._zero_gravity if self._zero_gravity is not None else self.kin.gravity(state.q)
        out = self.law.torque(g, self.g_d, J_b, state.qdot, r.k, r.d, gravity)
        r.tau = out.tau if self.null_space is None else out.tau + self.null_space.torque(J_b, state.q, state.qdot)
        r.law_scale = 1.0
        timer.lap(LAW)

        # --- safety: force and workspace as for admittance; the measured tool speed beyond its limit is a stop
        verdict = self.safety.check(r.force, p, J_b, state.qdot, torque=True)
        r.stop = verdict if isinstance(verdict, StopReason) else None
        if r.stop is not None:
            r.message = self.safety.message
        timer.lap(SAFETY)
        return r

    def rehearse(self, state: RobotState, t: float, interrupted=None) -> None:
        """Shortly before the next status is due (``loop.rehearse_s``), changing nothing: the compiled tick's call on
        copies of its state, so that its code and data are warm when the status comes (docs/realtime.md measures it);
        on the section path, the admittance law's Weyl reference only (its SVD off the tick). ``interrupted()`` (the
        link's ``status_waiting``) True raises RehearsalCut: a status never waits for a rehearsal."""
        if interrupted is not None and interrupted():
            raise RehearsalCut
        if self.compiled is not None:
            self.compiled.rehearse(state, t)
        elif self.J_b is not None and self.law.actuation != "torque":
            self.law.refresh_reference(self.J_b)

    def warm_up(self, q) -> None:
        """One dry tick at q before the link connects, so first-call costs (compiling the kernels, LAPACK, pinocchio)
        stay out of the loop."""
        with notice_if_slow(2.0, lambda: log.info("kernels_compiling", note=KERNELS_COMPILING)):
            self._warm_up(q)

    def _warm_up(self, q) -> None:
        K.compile_all()  # the limiter and the checks use the kernels whatever controller.fast_path says
        self.kin.update(np.asarray(q, dtype=float))
        g = self.kin.pose()
        T_e = self.ft.process(np.zeros(6), g[:3, :3])
        e_G = G.gcev(g, self.g_d, check=False)
        s_in = e_G if self.source.input == "gcev" else G.cev(g, self.g_d, check=False)
        k = self.source.stiffness(s_in, 0.0)
        J_b = self.kin.jacobian_body()
        d = self.arbiter.mapping.damping(k)
        if self.law.actuation == "torque":
            self.law.torque(g, self.g_d, J_b, np.zeros(J_b.shape[1]), k, d, self.kin.gravity(q))
            self.safety.check(0.0, g[:3, 3], J_b, np.zeros(J_b.shape[1]), torque=True)
        else:
            out = self.law.step(g, self.g_d, J_b, T_e, k, d)
            self.safety.check(0.0, g[:3, 3], J_b, out.qdot)
        self.task.inserted(g)
        if self.compiled is not None:
            self.compiled.compile()
        self.reset()
