"""The tick as one compiled call: kinematics, task, F/T, gains, law and safety over arrays packed once at start-up.

``torque_tick`` and ``velocity_tick`` are ``ControlStep.observe`` + ``control`` (control/step.py), section for
section, on the kernels of core.kernels: the tool pose and J_b, the success test, the F/T contact wrench, its filter
and guard, e_G, the base gain source (a phase schedule or the policy's MLP, or a stiffness handed in), the arbiter's
clamp and slew; then a torque law (GIC, eq. control_law_mod; CIC, eq. conventional_impedance) with G(q) of a revolute
chain, or an admittance law (GAC, eq. desired_admittance; CAC) on any joint count, its DLS by a Jacobi SVD in the
same call (no LAPACK) where Weyl's bound does not prove the solve undamped; a redundant arm's posture in the null
space; and the force, workspace and tool-speed checks. The readable parts stay its configuration and its reference
(tests/test_compiled_tick.py holds the two to 1e-12 on recorded runs); control/compiled.py packs them.

Five arrays carry everything, so that the call's dispatch checks five arguments instead of fifty:
``I`` integers (sizes, switches, offsets into P), ``P`` the constant parameters, ``S`` the state a tick carries to the
next, ``x`` this tick's inputs, ``O`` its outputs (a fresh array each tick: the result's views outlive it).
"""

from __future__ import annotations

import math

import numpy as np

from gac_runtime.core.kernels import (_JIT, admittance_tick, cev_into, chain_pose_jacobian, contact_wrench_into,
                                      dls_into, ft_guard_step, gcev_into, hole_depth_lateral, impedance_tick,
                                      jacobi_svd_into, min_norm_solve_into, njit, scale_into_limits, solve_into,
                                      tool_speed_or_outside)

# --- I: sizes and switches, then where each group of parameters starts in P
(I_N, I_CARTESIAN, I_SOURCE, I_INPUT_CEV, I_N_PHASES, I_N_LAYERS, I_FILTER, I_GUARD, I_GRAVITY, I_NULL, I_SVD_EVERY,
 O_CHAIN, O_TASK, O_GD, O_FT, O_GUARD, O_ARB, O_SAFETY, O_NULL, O_GRAV, O_LAW, O_PHASES, O_MLP, I_ALIGNED, I_LAYERS) = range(25)
# (O_LAW: an admittance law's dt M^-1 (6), its joint-speed limits (n), the DLS threshold and lambda_max; O_NULL: the
# posture's stiffness, damping, velocity gain, pinv rcond, then its joint-speed limits (n))
# (O_CHAIN: each joint's placement (n 4x4), axis (n 3), the tool frame (4x4); I_ALIGNED: where in I the joints' axis
# kinds are, ``chain_pose_jacobian``'s ``aligned``; I_LAYERS on: the MLP's (out, in) per layer)
SOURCE_GIVEN, SOURCE_PHASES, SOURCE_MLP = 0, 1, 2  # the base stiffness: handed in (x), a phase schedule, the MLP

# --- S: the state carried from tick to tick (offsets; from S_Q0 on, sizes in n: ``s_layout``)
S_FILTERED, S_GUARD_PREV, S_GUARD_P, S_GUARD_ST = 0, 6, 12, 24
S_INSIDE_SINCE, S_PEAK, S_PHASE, S_K, S_HAS_K, S_D, S_HAS_D, S_AdT_BIAS, S_BIAS = 30, 31, 32, 33, 39, 40, 46, 47, 53
S_V, S_SIGMA_REF, S_SINCE_SVD = 56, 62, 63  # an admittance law's twist V, Weyl's reference sigma_min and its age
S_Q0 = 64  # the null space's posture q_0 (n), then S_Q0 + n: has q_0


@njit(**_JIT)
def s_layout(n):
    """Where S's n-sized parts start: an admittance law's Weyl reference J_ref (6 x n) and J_s (6 x n), the joint
    frames' scratch R_w (9n), p_w (3n); and S's size."""
    j_ref = S_Q0 + n + 1
    frames = j_ref + 12 * n
    return j_ref, j_ref + 6 * n, frames, frames + 12 * n


# --- x: this tick's inputs: q at X_Q, qdot at X_Q + n
X_T, X_MODE, X_TARGET, X_D_MODE, X_D_TARGET, X_WRENCH, X_Q = 0, 1, 2, 8, 9, 15, 21

# --- O: outputs
(OUT_STOP, OUT_DEPTH, OUT_LATERAL, OUT_FORCE, OUT_STEP, OUT_SPEED, OUT_SCALE, OUT_BOUND) = range(8)
OUT_T_E, OUT_E_G, OUT_K, OUT_D, OUT_BASE_K, OUT_CMD = 8, 14, 20, 26, 32, 38  # the command (tau or qdot): n entries

# stop codes (OUT_STOP)
STOP_NONE, STOP_SUCCESS, STOP_FT_ZEROED, STOP_FT_PUSHED, STOP_FORCE, STOP_WORKSPACE, STOP_SPEED = range(7)


@njit(**_JIT)
def chain_gravity_into(R_w, p_w, axes, mass, lever, gvec, tau):
    """G(q) of a revolute chain from its joint frames (``chain_pose_jacobian``'s R_w, p_w): tau_j = -w_j . sum_{i>=j}
    (c_i - p_j) x m_i g, with c_i = p_i + R_i lever_i each body's centre of mass and w_j = R_j a_j."""
    n = tau.shape[0]
    mx = my = mz = 0.0  # the subtree's first moment sum m_i c_i, and its mass
    m_sub = 0.0
    for j in range(n - 1, -1, -1):
        R = R_w[j]
        cx = p_w[j, 0] + R[0, 0] * lever[j, 0] + R[0, 1] * lever[j, 1] + R[0, 2] * lever[j, 2]
        cy = p_w[j, 1] + R[1, 0] * lever[j, 0] + R[1, 1] * lever[j, 1] + R[1, 2] * lever[j, 2]
        cz = p_w[j, 2] + R[2, 0] * lever[j, 0] + R[2, 1] * lever[j, 1] + R[2, 2] * lever[j, 2]
        mx += mass[j] * cx
        my += mass[j] * cy
        mz += mass[j] * cz
        m_sub += mass[j]
        rx, ry, rz = mx - m_sub * p_w[j, 0], my - m_sub * p_w[j, 1], mz - m_sub * p_w[j, 2]  # sum m_i (c_i - p_j)
        tx = ry * gvec[2] - rz * gvec[1]  # (sum m_i (c_i - p_j)) x g: the subtree's weight's moment about joint j
        ty = rz * gvec[0] - rx * gvec[2]
        tz = rx * gvec[1] - ry * gvec[0]
        wx = R[0, 0] * axes[j, 0] + R[0, 1] * axes[j, 1] + R[0, 2] * axes[j, 2]
        wy = R[1, 0] * axes[j, 0] + R[1, 1] * axes[j, 1] + R[1, 2] * axes[j, 2]
        wz = R[2, 0] * axes[j, 0] + R[2, 1] * axes[j, 1] + R[2, 2] * axes[j, 2]
        tau[j] = -(wx * tx + wy * ty + wz * tz)


@njit(**_JIT)
def null_space_torque_into(J, q, qdot, q_0, stiffness, damping, tau, JJt, y, z, LU):
    """tau += N^T (K_n (q_0 - q) - D_n qdot), N^T = I - J^T (J J^T)^-1 J (redundancy.NullSpace.torque, J of full row
    rank); False (nothing added) where J J^T is singular."""
    n = q.shape[0]
    for i in range(6):
        for k in range(6):
            s = 0.0
            for j in range(n):
                s += J[i, j] * J[k, j]
            JJt[i, k] = s
    for i in range(6):
        s = 0.0
        for j in range(n):
            s += J[i, j] * (stiffness * (q_0[j] - q[j]) - damping * qdot[j])
        y[i] = s
    if not solve_into(JJt, y, z, LU):
        return False
    for j in range(n):
        s = 0.0
        for i in range(6):
            s += J[i, j] * z[i]
        tau[j] += stiffness * (q_0[j] - q[j]) - damping * qdot[j] - s
    return True


@njit(**_JIT)
def null_space_velocity_into(J, q, q_0, gain, qdot_max, qdot, e, y, z, Q, R):
    """qdot += N k_v (q_0 - q), N = I - J^+ J by the least-norm solve, the posture part shrunk so that no joint
    exceeds qdot_max (redundancy.NullSpace.velocity); False (nothing added) where the solve finds J singular (its
    callers: only once Weyl's bound has proven sigma_min above the DLS threshold)."""
    n = q.shape[0]
    for j in range(n):
        e[j] = gain * (q_0[j] - q[j])
    for i in range(6):
        s = 0.0
        for j in range(n):
            s += J[i, j] * e[j]
        y[i] = s
    x = np.empty(n)
    if not min_norm_solve_into(J, y, x, Q, R, z):
        return False
    for j in range(n):
        e[j] -= x[j]  # the posture velocity, projected
    _add_within_room(e, qdot, qdot_max)
    return True


@njit(**_JIT)
def _add_within_room(e, qdot, qdot_max):
    """qdot += e, e shrunk so that no joint exceeds qdot_max (NullSpace.velocity's room: what the task left)."""
    shrink = math.inf
    for j in range(qdot.shape[0]):
        room = max(qdot_max[j] - abs(qdot[j]), 0.0)
        if abs(e[j]) > room:
            shrink = min(shrink, room / abs(e[j]))
    for j in range(qdot.shape[0]):
        qdot[j] += e[j] * shrink if shrink < math.inf else e[j]


@njit(**_JIT)
def null_space_velocity_svd_into(W, s, rcond, q, q_0, gain, qdot_max, qdot, e):
    """``null_space_velocity_into`` from J's SVD (``kernels.jacobi_svd_into``'s W, s): J^+ J = W_r W_r^T over the
    singular values above rcond x the largest, as np.linalg.pinv truncates (the reference's projector near a
    singularity)."""
    n = q.shape[0]
    s_max = 0.0
    for k in range(6):
        s_max = max(s_max, s[k])
    for j in range(n):
        e[j] = gain * (q_0[j] - q[j])
    c = np.zeros(6)
    for k in range(6):
        if s[k] > rcond * s_max:
            for j in range(n):
                c[k] += W[j, k] * e[j]
    for j in range(n):
        v = 0.0
        for k in range(6):
            v += W[j, k] * c[k]
        e[j] -= v
    _add_within_room(e, qdot, qdot_max)


@njit(**_JIT)
def _phase_stiffness(P, o, n_phases, e, t, S, k):
    """``PhaseSchedule.stiffness``: move on while the phase's ``until`` holds (NaN: no such condition, all NaN: none);
    the phase's 6 gains into k. Each phase is 10 entries at P[o:]: gains, then lateral_below, rotation_below,
    axial_above, after_s."""
    i = int(S[S_PHASE])
    while i + 1 < n_phases:
        c = o + 10 * i + 6
        lat, rot, axial, after = P[c], P[c + 1], P[c + 2], P[c + 3]
        if math.isnan(lat) and math.isnan(rot) and math.isnan(axial) and math.isnan(after):
            break
        if not math.isnan(lat) and math.hypot(e[0], e[1]) >= lat:
            break
        if not math.isnan(rot) and math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5]) >= rot:
            break
        if not math.isnan(axial) and e[2] <= axial:
            break
        if not math.isnan(after) and t < after:
            break
        i += 1
    S[S_PHASE] = i
    for j in range(6):
        k[j] = P[o + 10 * i + j]


@njit(cache=True, nogil=True, fastmath={"reassoc"}, error_model="numpy")
def _dense_into(P, w, b, n_out, n_in, x, y, last):
    """y = tanh(W x + b) (``last``) or max(W x + b, 0), W row-major at P[w:], b at P[b:]. Each row's sum may be
    reassociated (fastmath "reassoc" only, so that it vectorizes): BLAS's W @ x sums in its own order too, and the two
    agree to round-off (tests/test_compiled_tick.py)."""
    for r in range(n_out):
        acc = 0.0
        W_r = P[w + r * n_in:w + (r + 1) * n_in]  # a row as its own view: indexed from 0, the loop vectorizes
        for c in range(n_in):
            acc += W_r[c] * x[c]
        y[r] = acc + P[b + r]
    for r in range(n_out):
        v = y[r]
        y[r] = math.tanh(v) if last else (v if v > 0.0 else 0.0)


@njit(**_JIT)
def _mlp_stiffness(P, o, I, n_layers, s, k):
    """``PolicySchedule.stiffness``: x = (s - mean) / std, ReLU hidden layers, tanh output, k = 10^(scale a + offset).
    P[o:]: mean, 1/std, scale, offset (6 each), then each layer's W (row-major) and b; I[I_LAYERS:]: (out, in) pairs."""
    width = 6
    for li in range(n_layers):
        if I[I_LAYERS + 2 * li] > width:
            width = I[I_LAYERS + 2 * li]
    x, y = np.empty(width), np.empty(width)
    for j in range(6):
        x[j] = (s[j] - P[o + j]) * P[o + 6 + j]
    w = o + 24
    for li in range(n_layers):
        n_out, n_in = I[I_LAYERS + 2 * li], I[I_LAYERS + 2 * li + 1]
        _dense_into(P, w, w + n_out * n_in, n_out, n_in, x, y, li == n_layers - 1)
        w += n_out * n_in + n_out
        x, y = y, x
    for j in range(6):
        k[j] = 10.0 ** (P[o + 12 + j] * x[j] + P[o + 18 + j])


@njit(**_JIT)
def _front(x, P, I, S, O, g, J_b):
    """Kinematics, task, F/T and gains, as ``ControlStep.observe`` + ``control`` up to the law: STOP_NONE, or a stop."""
    n = I[I_N]
    q = x[X_Q:X_Q + n]
    t = x[X_T]

    # --- kinematics: the tool pose g and J_b at q (pinocchio's bits), the joint frames kept for G(q)
    c = I[O_CHAIN]
    placements, axes, tool = P[c:c + 16 * n].reshape((n, 4, 4)), P[c + 16 * n:c + 19 * n].reshape((n, 3)), \
        P[c + 19 * n:c + 19 * n + 16].reshape((4, 4))
    w = s_layout(n)[2]
    R_w, p_w = S[w:w + 9 * n].reshape((n, 3, 3)), S[w + 9 * n:w + 12 * n].reshape((n, 3))
    chain_pose_jacobian(q, placements, axes, I[I[I_ALIGNED]:I[I_ALIGNED] + n], tool, R_w, p_w, g, J_b)

    # --- task: a peg inserted deep enough (for hold_s) ends the episode before anything else is computed
    o = I[O_TASK]
    hole_inv = P[o:o + 16].reshape((4, 4))
    depth, lateral = hole_depth_lateral(hole_inv, g)
    O[OUT_DEPTH], O[OUT_LATERAL] = depth, lateral
    if depth >= P[o + 16] and lateral <= P[o + 17]:
        if math.isnan(S[S_INSIDE_SINCE]):
            S[S_INSIDE_SINCE] = t
        if t - S[S_INSIDE_SINCE] >= P[o + 18]:
            O[OUT_STOP] = STOP_SUCCESS
            return STOP_SUCCESS
    else:
        S[S_INSIDE_SINCE] = np.nan

    # --- F/T: bias and tool weight off, wrench moved to the tool point in tool axes, low-pass; the guard's checks
    o = I[O_FT]
    AdT, AdT_W, mg = P[o:o + 36].reshape((6, 6)), P[o + 36:o + 54].reshape((6, 3)), P[o + 54:o + 57]
    raw, T = x[X_WRENCH:X_WRENCH + 6], O[OUT_T_E:OUT_T_E + 6]
    force = contact_wrench_into(AdT, raw, S[S_AdT_BIAS:S_AdT_BIAS + 6], AdT_W, g, mg, T)
    if I[I_FILTER]:
        alpha, F = P[o + 66], S[S_FILTERED:S_FILTERED + 6]
        for i in range(6):
            F[i] = F[i] + alpha * (T[i] - F[i])
            T[i] = F[i]
        force = math.sqrt(T[0] * T[0] + T[1] * T[1] + T[2] * T[2])
    O[OUT_FORCE] = force
    if force > S[S_PEAK]:
        S[S_PEAK] = force
    if I[I_GUARD]:
        c = I[O_GUARD]
        code = ft_guard_step(raw, T, g, S[S_GUARD_PREV:S_GUARD_PREV + 6], S[S_GUARD_P:S_GUARD_P + 12],
                             S[S_GUARD_ST:S_GUARD_ST + 6], P[c], P[c + 1], P[c + 2], P[c + 3], P[c + 4], P[c + 5], P[c + 6])
        if code & 1:  # fell to zero: a bias only where the unloaded tool reads at least zeroed_step_n (FtGuard)
            step = S[S_GUARD_ST + 3]
            R_ts = P[o + 57:o + 66].reshape((3, 3))
            u = np.empty(3)  # bias + the tool weight's force on the sensor, (R_wt R_ts)^T m g
            for i in range(3):
                s = 0.0
                for j in range(3):
                    s += (g[j, 0] * R_ts[0, i] + g[j, 1] * R_ts[1, i] + g[j, 2] * R_ts[2, i]) * mg[j]
                u[i] = S[S_BIAS + i] + s
            O[OUT_STEP] = step
            if step >= P[c + 2] and math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) >= P[c + 2]:
                O[OUT_STOP] = STOP_FT_ZEROED
                return STOP_FT_ZEROED
        if code & 2:
            O[OUT_STOP] = STOP_FT_PUSHED
            return STOP_FT_PUSHED

    # --- gains: the base source reads its error vector; the arbiter bounds and slews what it picked
    g_d = P[I[O_GD]:I[O_GD] + 16].reshape((4, 4))
    e_G = O[OUT_E_G:OUT_E_G + 6]
    gcev_into(g, g_d, e_G)
    s_in = e_G
    if I[I_INPUT_CEV]:
        s_in = np.empty(6)
        cev_into(g, g_d, s_in)
    base = O[OUT_BASE_K:OUT_BASE_K + 6]
    src = I[I_SOURCE]
    if src == SOURCE_PHASES:
        _phase_stiffness(P, I[O_PHASES], I[I_N_PHASES], s_in, t, S, base)
    elif src == SOURCE_MLP:
        _mlp_stiffness(P, I[O_MLP], I, I[I_N_LAYERS], s_in, base)
    else:
        for i in range(6):
            base[i] = x[X_TARGET + i]
    target = base if x[X_MODE] == 0.0 else x[X_TARGET:X_TARGET + 6]  # the base source's, or the channel's
    a = I[O_ARB]
    alpha, k_min, k_max, df = P[a], P[a + 1:a + 7], P[a + 7:a + 13], P[a + 13]
    k, d, k_prev = O[OUT_K:OUT_K + 6], O[OUT_D:OUT_D + 6], S[S_K:S_K + 6]
    for i in range(6):
        tc = min(max(target[i], k_min[i]), k_max[i])
        k[i] = tc if S[S_HAS_K] == 0.0 else k_prev[i] + alpha * (tc - k_prev[i])
        k_prev[i] = k[i]
        d[i] = df * math.sqrt(k[i])
    S[S_HAS_K] = 1.0
    if x[X_D_MODE] != 0.0:  # a damping override from the channel, slewed as the stiffness is
        d_prev = S[S_D:S_D + 6]
        for i in range(6):
            dt_ = x[X_D_TARGET + i]
            d_prev[i] = dt_ if S[S_HAS_D] == 0.0 else d_prev[i] + alpha * (dt_ - d_prev[i])
            d[i] = d_prev[i]
        S[S_HAS_D] = 1.0
    else:
        S[S_HAS_D] = 0.0
    return STOP_NONE


@njit(**_JIT)
def torque_tick(x, P, I, S, O, g, J_b):
    """One torque-law tick (``ControlStep.observe`` + ``control`` + ``_torque``) into O, g and J_b; returns the stop
    code (STOP_NONE: tau at O[OUT_CMD:] is the command)."""
    code = _front(x, P, I, S, O, g, J_b)
    if code != STOP_NONE:
        O[OUT_STOP] = code
        return code
    n = I[I_N]
    q, qdot = x[X_Q:X_Q + n], x[X_Q + n:X_Q + 2 * n]
    k, d = O[OUT_K:OUT_K + 6], O[OUT_D:OUT_D + 6]
    g_d = P[I[O_GD]:I[O_GD] + 16].reshape((4, 4))
    c = I[O_CHAIN]
    axes = P[c + 16 * n:c + 19 * n].reshape((n, 3))
    w = s_layout(n)[2]
    R_w, p_w = S[w:w + 9 * n].reshape((n, 3, 3)), S[w + 9 * n:w + 12 * n].reshape((n, 3))

    # --- law: T = J^T (-f - K_d V) + G(q), the posture in the null space of a redundant arm
    tau = O[OUT_CMD:OUT_CMD + n]
    gravity = np.zeros(n)
    if I[I_GRAVITY]:  # (0: the robot compensates gravity itself)
        c = I[O_GRAV]
        chain_gravity_into(R_w, p_w, axes, P[c + 3:c + 3 + n], P[c + 3 + n:c + 3 + 4 * n].reshape((n, 3)), P[c:c + 3],
                           gravity)
    f, V = np.empty(6), np.empty(6)
    impedance_tick(I[I_CARTESIAN] != 0, g, g_d, J_b, qdot, k, d, gravity, tau, f, V, np.empty((3, 3)), np.empty((6, n)))
    if I[I_NULL]:
        q_0, c = S[S_Q0:S_Q0 + n], I[O_NULL]
        if S[S_Q0 + n] == 0.0:  # the posture held: the episode's first control tick's
            for j in range(n):
                q_0[j] = q[j]
            S[S_Q0 + n] = 1.0
        null_space_torque_into(J_b, q, qdot, q_0, P[c], P[c + 1], tau, np.empty((6, 6)), np.empty(6), np.empty(6),
                               np.empty((6, 6)))

    # --- safety: force and workspace; the measured tool speed beyond its limit is a stop
    code = _force_and_box(P, I, O, g, J_b, qdot)
    if code == STOP_NONE and O[OUT_SPEED] > P[I[O_SAFETY] + 7]:
        code = STOP_SPEED
    O[OUT_STOP] = code
    return code


@njit(**_JIT)
def _force_and_box(P, I, O, g, J_b, qdot):
    """``Safety.check``'s stops common to both actuations: the contact force, the tool point outside its box; the
    tool-point speed |J_b[:3] qdot| into O[OUT_SPEED]."""
    c = I[O_SAFETY]
    if O[OUT_FORCE] > P[c + 6]:
        return STOP_FORCE
    p = np.empty(3)
    p[0], p[1], p[2] = g[0, 3], g[1, 3], g[2, 3]
    v_tool = tool_speed_or_outside(p, P[c:c + 3], P[c + 3:c + 6], J_b, qdot)
    O[OUT_SPEED] = v_tool
    return STOP_WORKSPACE if v_tool < 0.0 else STOP_NONE


@njit(**_JIT)
def velocity_tick(x, P, I, S, O, g, J_b):
    """One admittance tick (``ControlStep.observe`` + ``control``) into O, g and J_b: the update and qdot = J^-1 V (six
    joints: LU; more: the least-norm solve) while Weyl's bound proves it undamped (``core.kernels.admittance_tick``),
    else the DLS by SVD, Weyl's reference renewed (``AdmittanceLaw._step_fast``: O[OUT_BOUND] < 0 on such a tick);
    then a redundant arm's posture and the safety step."""
    code = _front(x, P, I, S, O, g, J_b)
    if code != STOP_NONE:
        O[OUT_STOP] = code
        return code
    n = I[I_N]
    g_d = P[I[O_GD]:I[O_GD] + 16].reshape((4, 4))
    c = I[O_LAW]
    j_ref, j_s, _, _ = s_layout(n)
    V, qdot, qdot_max = S[S_V:S_V + 6], O[OUT_CMD:OUT_CMD + n], P[c + 6:c + 6 + n]
    J_s, J_ref = S[j_s:j_s + 6 * n].reshape((6, n)), S[j_ref:j_ref + 6 * n].reshape((6, n))
    LU = np.empty((6, 6)) if n == 6 else np.empty((n + 7, 6))  # the solve's scratch (more joints: R, Q, y)

    # --- law: V(k+1) = V(k) + dt M^-1 (T_e - f - K_d V(k)), qdot_d = J^-1 V(k+1)
    bound, scale = admittance_tick(I[I_CARTESIAN] != 0, g, g_d, J_b, O[OUT_T_E:OUT_T_E + 6], O[OUT_K:OUT_K + 6],
                                   O[OUT_D:OUT_D + 6], V, P[c:c + 6], np.empty(6), np.empty((3, 3)), J_s, J_ref,
                                   S[S_SIGMA_REF], S[S_SINCE_SVD] < I[I_SVD_EVERY], P[c + 6 + n], qdot, LU, qdot_max)
    O[OUT_BOUND] = bound
    W, s = np.empty((n, 6)), np.empty(6)
    if bound < 0.0:  # not proven undamped (or the reference aged): the DLS by SVD, the reference renewed with it
        s_min = dls_into(J_s if I[I_CARTESIAN] else J_b, V, P[c + 6 + n], P[c + 7 + n], qdot, W, np.empty((6, 6)), s)
        for i in range(6):
            for j in range(n):
                J_ref[i, j] = J_b[i, j]
        S[S_SIGMA_REF], S[S_SINCE_SVD] = s_min, 0.0
        scale = scale_into_limits(qdot, qdot_max, V)
    else:
        S[S_SINCE_SVD] += 1.0
    O[OUT_SCALE] = scale

    # --- a redundant arm's posture in the null space (from the SVD where one was taken: the reference's pinv)
    if I[I_NULL]:
        q, q_0, c = x[X_Q:X_Q + n], S[S_Q0:S_Q0 + n], I[O_NULL]
        if S[S_Q0 + n] == 0.0:  # the posture held: the episode's first control tick's
            for j in range(n):
                q_0[j] = q[j]
            S[S_Q0 + n] = 1.0
        if bound < 0.0 or not null_space_velocity_into(J_b, q, q_0, P[c + 2], P[c + 4:c + 4 + n], qdot, np.empty(n),
                                                        np.empty(6), np.empty(6), np.empty((n, 6)), np.empty((6, 6))):
            if bound >= 0.0:  # (the solve found J_b singular: Weyl's bound said otherwise; the SVD decides)
                jacobi_svd_into(J_b, W, np.empty((6, 6)), s)
            null_space_velocity_svd_into(W, s, P[c + 3], q, q_0, P[c + 2], P[c + 4:c + 4 + n], qdot, np.empty(n))

    # --- safety: force and workspace stop the episode; the tool-speed limit scales command and state
    return velocity_safety(P, I, S, O, g, J_b)


@njit(**_JIT)
def velocity_safety(P, I, S, O, g, J_b):
    """``Safety.check`` on an admittance command: force and workspace stops, the tool-point speed scaled into its
    limit with the twist state (``AdmittanceLaw.rescale``)."""
    c = I[O_SAFETY]
    qdot = O[OUT_CMD:OUT_CMD + I[I_N]]
    code = _force_and_box(P, I, O, g, J_b, qdot)
    if code != STOP_NONE:
        O[OUT_STOP] = code
        return code
    v_tool = O[OUT_SPEED]
    if v_tool > P[c + 8]:
        s = P[c + 8] / v_tool
        for i in range(6):
            S[S_V + i] = S[S_V + i] * s
        for i in range(qdot.shape[0]):
            qdot[i] = qdot[i] * s
    O[OUT_STOP] = STOP_NONE
    return STOP_NONE
