"""``CompiledTick``: a control tick as one compiled call (core.tick) over a ControlStep's parts.

Built once per runtime from the parts' configuration (task, F/T processor and guard, gain source, arbiter, law,
safety, null space, kinematics), which stay the reference path and keep the state a reader asks for (the arbiter's
k, the schedule's phase, the monitor's success timer, the peak force, an admittance law's twist V and its Weyl
reference): each tick copies those few values in and out, and the F/T filter and guard run on the kernel's own copy
from the first control tick of an episode on. A gain source that is neither a phase schedule nor an MLP has its
stiffness handed in. ``CompiledTick.build`` says why not (a string) where a part has no compiled form: the
pinocchio kinematics, the reference path.
"""

from __future__ import annotations

import math

import numpy as np

from gac_runtime.control.gain_source import PhaseSchedule
from gac_runtime.control.stop import StopReason
from gac_runtime.core import kernels as K
from gac_runtime.core import tick as T


class CompiledTick:
    """The packed arrays of one ControlStep's tick, and the call that runs it."""

    def __init__(self, step):
        self.step = step
        kin, ft, law, arbiter, safety, src = step.kin, step.ft, step.law, step.arbiter, step.safety, step.source
        n = kin.robot.dof
        self.n = n
        I = np.zeros(T.I_LAYERS, dtype=np.int64)
        P: list[np.ndarray] = []

        def put(slot: int, *arrays) -> None:
            I[slot] = sum(a.size for a in P)
            P.extend(np.ravel(np.asarray(a, dtype=float)) for a in arrays)

        placements, axes, aligned, tool = kin._chain[:4]
        put(T.O_CHAIN, placements, axes, tool)
        task = step.task
        s = task.cfg.success
        put(T.O_TASK, task._hole_inv, [s.min_depth_m, s.max_lateral_m, s.hold_s])
        put(T.O_GD, step.g_d)
        put(T.O_FT, ft._AdT, ft._AdT_W, ft._mg, ft._R_ts, [ft.alpha])
        gd = ft.guard
        put(T.O_GUARD, gd._args)
        put(T.O_ARB, [arbiter.alpha], arbiter.k_min, arbiter.k_max, [arbiter.mapping.damping_factor])
        sc = safety.cfg
        put(T.O_SAFETY, safety._ws_min, safety._ws_max, [sc.max_force_n, sc.max_tool_speed_torque_m_s, sc.max_tool_speed_m_s])
        self.torque = law.actuation == "torque"
        if not self.torque:
            put(T.O_LAW, law._dt_Minv, law.qdot_max, [law.dls.sigma_threshold, law.dls.lambda_max])
            I[T.I_SVD_EVERY] = law.SVD_EVERY
        ns = step.null_space
        if ns is not None:  # the torque law's posture stiffness and damping, the admittance law's gain and room
            put(T.O_NULL, [ns.params.stiffness, ns.d, ns.params.velocity_gain, ns.params.rcond], ns.qdot_max)
        if step._zero_gravity is None:  # G(q) of the chain (else the robot compensates gravity itself)
            mass, lever, gvec = kin.chain_inertial()
            put(T.O_GRAV, gvec, mass, lever)
            I[T.I_GRAVITY] = 1
        layers: list[int] = []
        if isinstance(src, PhaseSchedule):
            I[T.I_SOURCE], I[T.I_N_PHASES] = T.SOURCE_PHASES, len(src.phases)
            rows = []
            for ph, k in zip(src.phases, src._k):
                u = ph.until
                cond = [math.nan] * 4 if u is None else [math.nan if v is None else float(v) for v in
                                                         (u.lateral_below_m, u.rotation_below, u.axial_above_m, u.after_s)]
                rows.append(np.r_[k, cond])
            put(T.O_PHASES, *rows)
        elif hasattr(src, "mlp"):
            Ws, bs, mean, inv_std, scale, offset = src.mlp()
            I[T.I_SOURCE], I[T.I_N_LAYERS] = T.SOURCE_MLP, len(Ws)
            put(T.O_MLP, mean, inv_std, scale, offset, *[a for W, b in zip(Ws, bs) for a in (W, b)])
            layers = [int(v) for W in Ws for v in W.shape]
        else:
            I[T.I_SOURCE] = T.SOURCE_GIVEN
        I[T.I_ALIGNED] = T.I_LAYERS + len(layers)
        self.I = np.ascontiguousarray(np.r_[I, np.array(layers, dtype=np.int64), np.asarray(aligned, dtype=np.int64)])
        self.I[T.I_N], self.I[T.I_CARTESIAN] = n, int(law._cartesian)
        self.I[T.I_INPUT_CEV] = int(src.input != "gcev")
        self.I[T.I_FILTER], self.I[T.I_GUARD] = int(ft.alpha < 1.0), int(gd.cfg.enabled)
        self.I[T.I_NULL] = int(ns is not None)
        self.P = np.ascontiguousarray(np.concatenate(P) if P else np.zeros(0))
        self._j_ref, _, _, size = T.s_layout.py_func(n)
        self.S = np.zeros(size)
        self.x = np.zeros(T.X_Q + 2 * n)
        self._n_out = T.OUT_CMD + n
        self._kernel = T.torque_tick if self.torque else T.velocity_tick
        if not self.torque:  # the law's Weyl reference lives in S: its own refresh (a rehearsal's) writes it there
            J_ref = self.S[self._j_ref:self._j_ref + 6 * n]
            J_ref[:] = law._J_ref.ravel()
            law._J_ref = J_ref.reshape(6, n)
        self._source_given = self.I[T.I_SOURCE] == T.SOURCE_GIVEN
        self._phases = isinstance(src, PhaseSchedule)
        self._synced = False
        self._g_d = step.g_d  # the goal packed into P (a new episode may give the controller another)

    @staticmethod
    def build(step) -> CompiledTick | str:
        """The compiled tick of ``step``, or why it has none."""
        if not K.AVAILABLE:
            return "numba is not installed"
        if not step.ft.fast:  # (what controller.fast_path sets in every part)
            return "controller.fast_path is off: the reference path runs"
        if not step.kin.fast:
            return "the kinematics are pinocchio's (controller.fast_kinematics is off or the arm is no revolute chain)"
        if step.law.actuation != "torque" and not step.law.fast:
            return f"the {step.law.name} law has no kernels for an arm of {step.kin.robot.dof} joints"
        return CompiledTick(step)

    def compile(self) -> None:
        """Compile (or load from numba's cache) the kernel, on a copy of the state (nothing of this tick changes)."""
        self._kernel(self.x.copy(), self.P, self.I, self.S.copy(), np.zeros(self._n_out), np.empty((4, 4)),
                     np.empty((6, self.n)))

    def reset(self) -> None:
        """A new episode: the F/T filter and guard are read from their objects again at its first control tick."""
        self._synced = False

    def _sync_in(self, S: np.ndarray) -> None:
        """The episode's first control tick (or a rehearsal before it, into its copy): the state the bias phase left in
        the F/T processor and guard."""
        ft, gd = self.step.ft, self.step.ft.guard
        S[T.S_FILTERED:T.S_FILTERED + 6] = ft._filtered
        S[T.S_GUARD_PREV:T.S_GUARD_PREV + 6] = gd._prev
        S[T.S_GUARD_P:T.S_GUARD_P + 12] = gd._p
        S[T.S_GUARD_ST:T.S_GUARD_ST + 6] = gd._st
        S[T.S_AdT_BIAS:T.S_AdT_BIAS + 6] = ft._AdT_bias
        S[T.S_BIAS:T.S_BIAS + 3] = ft.bias_estimate()[:3]

    def _sync_out(self) -> None:
        """An episode's stop: the F/T filter and guard state back into their objects (messages and later reads)."""
        ft, gd, S = self.step.ft, self.step.ft.guard, self.S
        ft._filtered = S[T.S_FILTERED:T.S_FILTERED + 6].copy()
        gd._prev, gd._p, gd._st = (S[a:a + m].copy() for a, m in ((T.S_GUARD_PREV, 6), (T.S_GUARD_P, 12), (T.S_GUARD_ST, 6)))

    def _prepare(self, state, t: float, target, d_target, S: np.ndarray) -> None:
        """This tick's inputs into x, and what the Python parts hold into S (the arbiter's pick, the timers, V)."""
        step, x, n = self.step, self.x, self.n
        arbiter, monitor = step.arbiter, step.monitor
        x[T.X_T] = t
        x[T.X_Q:T.X_Q + n] = state.q
        x[T.X_Q + n:T.X_Q + 2 * n] = state.qdot
        x[T.X_WRENCH:T.X_WRENCH + 6] = state.wrench
        if target is None:
            x[T.X_MODE] = 0.0
        else:
            x[T.X_MODE] = 1.0
            x[T.X_TARGET:T.X_TARGET + 6] = target
        if d_target is None:
            x[T.X_D_MODE] = 0.0
        else:
            x[T.X_D_MODE] = 1.0
            x[T.X_D_TARGET:T.X_D_TARGET + 6] = d_target
        if step.g_d is not self._g_d:  # the goal the controller is given, drawn per episode (hole.pose_error)
            self._g_d = step.g_d
            self.P[self.I[T.O_GD]:self.I[T.O_GD] + 16] = np.ravel(step.g_d)
        S[T.S_INSIDE_SINCE] = math.nan if monitor.inside_since is None else monitor.inside_since
        S[T.S_PEAK] = step.peak_force
        S[T.S_HAS_K] = 0.0 if arbiter.k is None else 1.0
        S[T.S_HAS_D] = 0.0 if arbiter.d_override is None else 1.0
        if self._phases:
            S[T.S_PHASE] = step.source.index
        ns = step.null_space
        if ns is not None:
            S[T.S_Q0 + n] = 0.0 if ns.q_0 is None else 1.0
        if not self.torque:
            law = step.law
            S[T.S_V:T.S_V + 6] = law.V
            S[T.S_SIGMA_REF], S[T.S_SINCE_SVD] = law._sigma_ref, law._since_svd

    def rehearse(self, state, t: float) -> None:
        """The tick's call on the last state and copies of its state, changing nothing (loop.rehearse_s): its code and
        data warm when the status comes. An admittance law's Weyl reference is refreshed first (its SVD off the tick)."""
        step = self.step
        if not self.torque and step.J_b is not None:
            step.law.refresh_reference(step.J_b)
        target, d_target = step.arbiter.pick()
        S = self.S.copy()
        if not self._synced:  # before the episode's first control tick: its state as that tick will find it
            self._sync_in(S)
        self._prepare(state, t, target, d_target, S)
        self._kernel(self.x, self.P, self.I, S, np.empty(self._n_out), np.empty((4, 4)), np.empty((6, self.n)))

    def control(self, state, t: float, now: float, r):
        """``ControlStep.observe`` and ``control``, into the TickResult r."""
        step, S, x, n = self.step, self.S, self.x, self.n
        arbiter, monitor = step.arbiter, step.monitor
        if not self._synced:
            self._sync_in(S)
            self._synced = True
        target, d_target = arbiter.resolve(now)
        self._prepare(state, t, target, d_target, S)
        if target is None and self._source_given:  # a source with no compiled form: its stiffness, handed in
            e = np.empty(6)
            step.observe(state)
            (K.gcev_into if step.source.input == "gcev" else K.cev_into)(step.g, step.g_d, e)
            x[T.X_TARGET:T.X_TARGET + 6] = step.source.stiffness(e, t)

        O, g, J_b = np.empty(self._n_out), np.empty((4, 4)), np.empty((6, n))  # new arrays: earlier ticks' stay
        code = self._kernel(x, self.P, self.I, S, O, g, J_b)
        step.kin.computed(x[T.X_Q:T.X_Q + n].copy(), g, J_b)
        step.g, step.J_b = g, J_b

        # --- back into the parts, and the result
        monitor.inside_since = None if math.isnan(S[T.S_INSIDE_SINCE]) else float(S[T.S_INSIDE_SINCE])
        r.depth, r.lateral = float(O[T.OUT_DEPTH]), float(O[T.OUT_LATERAL])
        if code == T.STOP_SUCCESS:
            r.stop, r.message = StopReason.SUCCESS, monitor.success_message(r.depth, r.lateral)
            return r
        step.peak_force = float(S[T.S_PEAK])
        r.T_e, r.force = O[T.OUT_T_E:T.OUT_T_E + 6], float(O[T.OUT_FORCE])
        if code in (T.STOP_FT_ZEROED, T.STOP_FT_PUSHED):
            self._sync_out()
            gd = step.ft.guard
            why = (gd._zeroed_message(float(O[T.OUT_STEP]), step.g[:3, :3]) if code == T.STOP_FT_ZEROED
                   else gd._pushed_message(r.force))
            r.stop, r.message = StopReason.FT_FAULT, f"F/T sensor: {why}; decelerating to rest"
            return r
        if self._phases:
            step.source.index = int(S[T.S_PHASE])
        r.e_G, r.k, r.d = O[T.OUT_E_G:T.OUT_E_G + 6], O[T.OUT_K:T.OUT_K + 6], O[T.OUT_D:T.OUT_D + 6]
        arbiter.applied(r.k, r.d if d_target is not None else None,
                        O[T.OUT_BASE_K:T.OUT_BASE_K + 6] if target is None else target)
        cmd = O[T.OUT_CMD:T.OUT_CMD + n]
        ns = step.null_space
        if ns is not None and ns.q_0 is None and S[T.S_Q0 + n] != 0.0:
            ns.q_0 = S[T.S_Q0:T.S_Q0 + n].copy()
        if self.torque:
            r.tau, r.law_scale = cmd, 1.0
        else:
            law = step.law
            if O[T.OUT_BOUND] < 0.0:  # near a singularity (or the 16th tick unrehearsed): the tick took the SVD
                law.svd_ticks += 1
            else:
                law.lu_ticks += 1
            law.V = S[T.S_V:T.S_V + 6].copy()
            law._sigma_ref, law._since_svd = float(S[T.S_SIGMA_REF]), int(S[T.S_SINCE_SVD])
            r.qdot, r.law_scale = cmd, float(O[T.OUT_SCALE])
        if code == T.STOP_NONE:
            r.stop = None
        else:
            self._sync_out()
            r.stop, r.message = step.safety.stop_for(code - T.STOP_FORCE, r.force, step.g[:3, 3], float(O[T.OUT_SPEED]))
        return r
