"""Compiled per-tick math (numba): the laws' fast path, the same equations as core.geometry / core.laws, written out.

The readable implementations stay the reference (``GeometricAdmittance.step`` and friends); tests hold these kernels
to them within 1e-12 on recorded and random inputs. Each kernel writes into arrays the caller preallocated and
allocates nothing. The DLS inverse: while the Jacobian's smallest singular value is provably above the damping
threshold, J^+ = J^-1 and a 6x6 LU solve gives it (a redundant arm's 6 x n J: the least-norm solve, by QR); the
proof is Weyl's inequality, sigma_min(J) >= sigma_min(J_ref) - ||J - J_ref||_F, against the last Jacobian whose SVD was taken. Otherwise the caller takes the SVD (near
singularities, and every ``SVD_EVERY`` ticks).

``AVAILABLE`` is False when numba cannot be imported: the laws then run their reference path (same numbers).
``compile_all()`` compiles (or loads from numba's cache) every kernel; the runtime calls it before the link connects.
"""

from __future__ import annotations

import importlib
import math
import sys

import numpy as np

try:
    from numba import njit
    AVAILABLE = True
except ImportError:  # pragma: no cover - exercised by tests/test_install.py with numba blocked
    AVAILABLE = False

    def njit(*args, **kwargs):
        return (lambda f: f) if not args or not callable(args[0]) else args[0]

_JIT = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")


@njit(**_JIT)
def gcev_into(g, g_d, e):
    """e_G = [R^T (p - p_d); (R_d^T R - R^T R_d)^v] (eq. eg), into e."""
    dx, dy, dz = g[0, 3] - g_d[0, 3], g[1, 3] - g_d[1, 3], g[2, 3] - g_d[2, 3]
    for i in range(3):
        e[i] = g[0, i] * dx + g[1, i] * dy + g[2, i] * dz
    a21 = g_d[0, 2] * g[0, 1] + g_d[1, 2] * g[1, 1] + g_d[2, 2] * g[2, 1]  # A = R_d^T R
    a12 = g_d[0, 1] * g[0, 2] + g_d[1, 1] * g[1, 2] + g_d[2, 1] * g[2, 2]
    a02 = g_d[0, 0] * g[0, 2] + g_d[1, 0] * g[1, 2] + g_d[2, 0] * g[2, 2]
    a20 = g_d[0, 2] * g[0, 0] + g_d[1, 2] * g[1, 0] + g_d[2, 2] * g[2, 0]
    a10 = g_d[0, 1] * g[0, 0] + g_d[1, 1] * g[1, 0] + g_d[2, 1] * g[2, 0]
    a01 = g_d[0, 0] * g[0, 1] + g_d[1, 0] * g[1, 1] + g_d[2, 0] * g[2, 1]
    e[3], e[4], e[5] = a21 - a12, a02 - a20, a10 - a01


@njit(**_JIT)
def cev_into(g, g_d, e):
    """e_C = [p - p_d; (R R_d^T - R_d R^T)^v], into e."""
    for i in range(3):
        e[i] = g[i, 3] - g_d[i, 3]
    b21 = g[2, 0] * g_d[1, 0] + g[2, 1] * g_d[1, 1] + g[2, 2] * g_d[1, 2]  # B = R R_d^T
    b12 = g[1, 0] * g_d[2, 0] + g[1, 1] * g_d[2, 1] + g[1, 2] * g_d[2, 2]
    b02 = g[0, 0] * g_d[2, 0] + g[0, 1] * g_d[2, 1] + g[0, 2] * g_d[2, 2]
    b20 = g[2, 0] * g_d[0, 0] + g[2, 1] * g_d[0, 1] + g[2, 2] * g_d[0, 2]
    b10 = g[1, 0] * g_d[0, 0] + g[1, 1] * g_d[0, 1] + g[1, 2] * g_d[0, 2]
    b01 = g[0, 0] * g_d[1, 0] + g[0, 1] * g_d[1, 1] + g[0, 2] * g_d[1, 2]
    e[3], e[4], e[5] = b21 - b12, b02 - b20, b10 - b01


@njit(**_JIT)
def elastic_wrench_into(g, g_d, k, f, A):
    """f_G = [R^T R_d Kp R_d^T (p - p_d); (KR R_d^T R - R^T R_d KR)^v] (eq. geometric_elastic), diagonal gains k."""
    for i in range(3):
        for j in range(3):
            A[i, j] = g_d[0, i] * g[0, j] + g_d[1, i] * g[1, j] + g_d[2, i] * g[2, j]
    dx, dy, dz = g[0, 3] - g_d[0, 3], g[1, 3] - g_d[1, 3], g[2, 3] - g_d[2, 3]
    u0 = k[0] * (g_d[0, 0] * dx + g_d[1, 0] * dy + g_d[2, 0] * dz)  # Kp R_d^T (p - p_d)
    u1 = k[1] * (g_d[0, 1] * dx + g_d[1, 1] * dy + g_d[2, 1] * dz)
    u2 = k[2] * (g_d[0, 2] * dx + g_d[1, 2] * dy + g_d[2, 2] * dz)
    for i in range(3):
        f[i] = A[0, i] * u0 + A[1, i] * u1 + A[2, i] * u2
    f[3] = k[5] * A[2, 1] - k[4] * A[1, 2]
    f[4] = k[3] * A[0, 2] - k[5] * A[2, 0]
    f[5] = k[4] * A[1, 0] - k[3] * A[0, 1]


@njit(**_JIT)
def weyl_margin(J, J_ref, sigma_ref):
    """A lower bound on sigma_min(J): sigma_min(J_ref) - ||J - J_ref||_F (Weyl)."""
    s = 0.0
    for i in range(J.shape[0]):
        for j in range(J.shape[1]):
            x = J[i, j] - J_ref[i, j]
            s += x * x
    return sigma_ref - math.sqrt(s)


@njit(**_JIT)
def solve_into(J, b, x, LU):
    """x = J^-1 b for a square J (LU with partial pivoting, in LU); False if J is numerically singular."""
    n = J.shape[0]
    for i in range(n):
        for j in range(n):
            LU[i, j] = J[i, j]
        x[i] = b[i]
    for c in range(n):
        p, best = c, abs(LU[c, c])
        for r in range(c + 1, n):
            if abs(LU[r, c]) > best:
                p, best = r, abs(LU[r, c])
        if best == 0.0:
            return False
        if p != c:
            for j in range(n):
                LU[c, j], LU[p, j] = LU[p, j], LU[c, j]
            x[c], x[p] = x[p], x[c]
        inv = 1.0 / LU[c, c]
        for r in range(c + 1, n):
            m = LU[r, c] * inv
            if m != 0.0:
                for j in range(c + 1, n):
                    LU[r, j] -= m * LU[c, j]
                x[r] -= m * x[c]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= LU[i, j] * x[j]
        x[i] = s / LU[i, i]
    return True


@njit(**_JIT)
def scale_into_limits(qdot, qdot_max, V):
    """Uniform scaling of qdot (and the twist state V with it) into |qdot_i| <= qdot_max_i; the scale (0: non-finite)."""
    ratio = 0.0
    for i in range(qdot.shape[0]):
        if not math.isfinite(qdot[i]):  # nothing that is not a number leaves: zero, and the state with it
            for j in range(qdot.shape[0]):
                qdot[j] = 0.0
            for j in range(V.shape[0]):
                V[j] *= 0.0
            return 0.0
        r = abs(qdot[i]) / qdot_max[i]
        if r > ratio:
            ratio = r
    if ratio <= 1.0:
        return 1.0
    s = 1.0 / ratio
    for i in range(qdot.shape[0]):
        qdot[i] *= s
    for i in range(V.shape[0]):
        V[i] *= s
    return s


@njit(**_JIT)
def cartesian_wrench_into(g, g_d, k, f):
    """K_C e_C, diagonal gains k, into f (eq. conventional_impedance)."""
    cev_into(g, g_d, f)
    for i in range(6):
        f[i] *= k[i]


@njit(**_JIT)
def world_jacobian_into(g, J_b, J_s):
    """J_s = blkdiag(R, R) J_b: the tool point's velocity and the angular velocity in world axes, into J_s."""
    for i in range(3):
        for j in range(J_b.shape[1]):
            J_s[i, j] = g[i, 0] * J_b[0, j] + g[i, 1] * J_b[1, j] + g[i, 2] * J_b[2, j]
            J_s[i + 3, j] = g[i, 0] * J_b[3, j] + g[i, 1] * J_b[4, j] + g[i, 2] * J_b[5, j]


@njit(**_JIT)
def gac_step(g, g_d, J_b, T_e, k, d, V, dt_Minv, f, A):
    """V_b(k+1) = V_b(k) + dt M^-1 (T_e - f_G - K_d V_b) (eq. desired_admittance), in place; f_G into f."""
    elastic_wrench_into(g, g_d, k, f, A)
    for i in range(6):
        V[i] = V[i] + dt_Minv[i] * (T_e[i] - f[i] - d[i] * V[i])


@njit(**_JIT)
def cac_step(g, g_d, J_b, T_e_b, k, d, V, dt_Minv, f, J_s):
    """V_s(k+1) = V_s(k) + dt M^-1 (T_e^s - K_C e_C - K_d V_s), in place; K_C e_C into f, J_s = blkdiag(R, R) J_b."""
    cartesian_wrench_into(g, g_d, k, f)
    world_jacobian_into(g, J_b, J_s)
    for i in range(3):
        ts = g[i, 0] * T_e_b[0] + g[i, 1] * T_e_b[1] + g[i, 2] * T_e_b[2]
        tr = g[i, 0] * T_e_b[3] + g[i, 1] * T_e_b[4] + g[i, 2] * T_e_b[5]
        V[i] = V[i] + dt_Minv[i] * (ts - f[i] - d[i] * V[i])
        V[i + 3] = V[i + 3] + dt_Minv[i + 3] * (tr - f[i + 3] - d[i + 3] * V[i + 3])


@njit(**_JIT)
def jacobi_svd_into(J, W, Z, s):
    """J (6 x n, n >= 6) = Z diag(s) W^T by one-sided Jacobi on the columns of J^T (Hestenes): W n x 6 with orthonormal
    columns (a zero singular value's column: zero), Z 6 x 6 orthogonal, s >= 0 unsorted. No LAPACK (numba's would import
    scipy in every process); relative accuracy, a few sweeps for six columns."""
    n = J.shape[1]
    for i in range(n):
        for k in range(6):
            W[i, k] = J[k, i]
    for i in range(6):
        for k in range(6):
            Z[i, k] = 1.0 if i == k else 0.0
    for _ in range(40):
        rotated = False
        for p in range(5):
            for q in range(p + 1, 6):
                a = b = c = 0.0
                for i in range(n):
                    a += W[i, p] * W[i, p]
                    b += W[i, q] * W[i, q]
                    c += W[i, p] * W[i, q]
                if c == 0.0 or abs(c) <= 1e-15 * math.sqrt(a * b):
                    continue
                rotated = True
                zeta = (b - a) / (2.0 * c)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                cs = 1.0 / math.sqrt(1.0 + t * t)
                sn = cs * t
                for i in range(n):
                    wp, wq = W[i, p], W[i, q]
                    W[i, p], W[i, q] = cs * wp - sn * wq, sn * wp + cs * wq
                for i in range(6):
                    zp, zq = Z[i, p], Z[i, q]
                    Z[i, p], Z[i, q] = cs * zp - sn * zq, sn * zp + cs * zq
        if not rotated:
            break
    for k in range(6):
        nrm = 0.0
        for i in range(n):
            nrm += W[i, k] * W[i, k]
        s[k] = math.sqrt(nrm)
        if s[k] > 0.0:
            for i in range(n):
                W[i, k] /= s[k]


@njit(**_JIT)
def dls_into(J, V, threshold, lambda_max, x, W, Z, s):
    """``limits.dls_inverse_apply`` on J's SVD by ``jacobi_svd_into`` (left in W, Z, s): x = W diag(s / (s^2 +
    lambda^2)) Z^T V, lambda^2 = lambda_max^2 (1 - (sigma_min / threshold)^2) below the threshold, else 0; returns
    sigma_min."""
    jacobi_svd_into(J, W, Z, s)
    s_min = s[0]
    for k in range(1, 6):
        s_min = min(s_min, s[k])
    lam2 = 0.0 if s_min >= threshold else lambda_max * lambda_max * (1.0 - (s_min / threshold) ** 2)
    w = np.empty(6)
    for k in range(6):
        u = 0.0
        for i in range(6):
            u += Z[i, k] * V[i]
        w[k] = s[k] / (s[k] * s[k] + lam2) * u
    for j in range(x.shape[0]):
        v = 0.0
        for k in range(6):
            v += W[j, k] * w[k]
        x[j] = v
    return s_min


@njit(**_JIT)
def min_norm_solve_into(J, b, x, Q, R, y):
    """x = J^+ b = J^T (J J^T)^-1 b, the least-norm solution of J x = b for a 6 x n J of full row rank (n > 6): J^T =
    Q R by modified Gram-Schmidt (Q n x 6, R 6 x 6 upper), then R^T y = b (y: 6) and x = Q y, so the error grows with
    J's condition number, not its square (the normal equations'); False if J is numerically rank-deficient."""
    n = J.shape[1]
    for k in range(6):
        for i in range(n):
            Q[i, k] = J[k, i]
        for j in range(k):
            r = 0.0
            for i in range(n):
                r += Q[i, j] * Q[i, k]
            R[j, k] = r
            for i in range(n):
                Q[i, k] -= r * Q[i, j]
        nrm = 0.0
        for i in range(n):
            nrm += Q[i, k] * Q[i, k]
        nrm = math.sqrt(nrm)
        if not nrm > 1e-300:
            return False
        R[k, k] = nrm
        for i in range(n):
            Q[i, k] /= nrm
    for i in range(6):
        s = b[i]
        for j in range(i):
            s -= R[j, i] * y[j]
        y[i] = s / R[i, i]
    for i in range(n):
        s = 0.0
        for k in range(6):
            s += Q[i, k] * y[k]
        x[i] = s
    return True


@njit(**_JIT)
def admittance_tick(cartesian, g, g_d, J_b, T_e, k, d, V, dt_Minv, f, A, J_s, J_ref, sigma_ref, use_bound, threshold, x,
                    LU, qdot_max):
    """One admittance tick in one pass: ``gac_step`` (or, ``cartesian``, ``cac_step``), then qdot = J^-1 V by LU into x
    (six joints; more: J^+ V by ``min_norm_solve_into``, LU then (n + 7) x 6: R, Q, y) while Weyl's bound proves
    sigma_min >= threshold, then ``scale_into_limits``. Returns (bound, scale); bound < 0: not solved (``use_bound``
    False, the bound below threshold, or J singular): V is updated, the caller takes the SVD."""
    if cartesian:
        cac_step(g, g_d, J_b, T_e, k, d, V, dt_Minv, f, J_s)
        J = J_s
    else:
        gac_step(g, g_d, J_b, T_e, k, d, V, dt_Minv, f, A)
        J = J_b
    bound = weyl_margin(J_b, J_ref, sigma_ref) if use_bound else -1.0
    if bound >= threshold:
        n = J.shape[1]
        if solve_into(J, V, x, LU) if n == 6 else min_norm_solve_into(J, V, x, LU[6:6 + n], LU[:6], LU[6 + n]):
            return bound, scale_into_limits(x, qdot_max, V)
    return -1.0, 1.0


@njit(**_JIT)
def impedance_tick(cartesian, g, g_d, J_b, qdot, k, d, gravity, tau, f, V, A, J_s):
    """T = J_b^T (-f_G - K_d V_b) + G, V_b = J_b qdot (eq. control_law_mod), or, ``cartesian``,
    T = J_s^T (-K_C e_C - K_d V_s) + G, V_s = J_s qdot (eq. conventional_impedance); any joint count; into tau, f, V."""
    n = J_b.shape[1]
    if cartesian:
        cartesian_wrench_into(g, g_d, k, f)
        world_jacobian_into(g, J_b, J_s)
        J = J_s
    else:
        elastic_wrench_into(g, g_d, k, f, A)
        J = J_b
    for i in range(6):
        v = 0.0
        for j in range(n):
            v += J[i, j] * qdot[j]
        V[i] = v
    for j in range(n):
        t = 0.0
        for i in range(6):
            t += J[i, j] * (-f[i] - d[i] * V[i])
        tau[j] = t + gravity[j]


@njit(**_JIT)
def torque_limit_into(want, last, has_last, tau_max, step_max, out):
    """``TorqueLimiter``: a non-finite entry keeps the last torque (0 without one), then |out - last| <= step_max and
    |out| <= tau_max, into out; returns whether anything was changed."""
    limited = False
    for i in range(want.shape[0]):
        w = want[i]
        if not math.isfinite(w):
            w = last[i] if has_last else 0.0
            limited = True
        o = w
        if has_last:
            o = min(max(w - last[i], -step_max[i]), step_max[i]) + last[i]
        o = min(max(o, -tau_max[i]), tau_max[i])
        if o != w:
            limited = True
        out[i] = o
    return limited


@njit(**_JIT)
def torque_within(tau, tau_max, applied, has_applied, step_max):
    """The emulated drive's check of a torque command, the common case: every value finite, |tau| <= tau_max and
    (from the torque applied last) |tau - applied| <= step_max."""
    for i in range(tau.shape[0]):
        if not math.isfinite(tau[i]) or abs(tau[i]) > tau_max[i]:
            return False
        if has_applied and abs(tau[i] - applied[i]) > step_max[i]:
            return False
    return True


@njit(**_JIT)
def deepest_penetration(geom, dist, geom_bodyid, body_a, body_b):
    """How deep body_a's geoms are in body_b's, m (0 when apart): the deepest of the contacts between the two."""
    deepest = 0.0
    for c in range(dist.shape[0]):
        a, b = geom_bodyid[geom[c, 0]], geom_bodyid[geom[c, 1]]
        if ((a == body_a and b == body_b) or (a == body_b and b == body_a)) and -dist[c] > deepest:
            deepest = -dist[c]
    return deepest


@njit(**_JIT)
def _row3(M, r, x, y, z):
    """Row r of M (3x3) times (x, y, z), summed as Eigen sums a fixed 3x3 product: rows 0 and 1 left to right (one packet
    of two), row 2 as its scalar reduction, M[2,0] x + (M[2,1] y + M[2,2] z)."""
    if r < 2:
        return M[r, 0] * x + M[r, 1] * y + M[r, 2] * z
    return M[r, 0] * x + (M[r, 1] * y + M[r, 2] * z)


@njit(**_JIT)
def chain_pose_jacobian(q, placements, axes, aligned, tool, R_w, p_w, g, J):
    """Forward kinematics of a serial chain of revolute joints and the tool frame's body Jacobian J_b (LOCAL), into g, J.

    pinocchio's ``computeJointJacobians`` + ``updateFramePlacement`` + ``getFrameJacobian(LOCAL)``, operation for operation
    (the same products in the same order, so the same bits: tests/test_fast_path.py): liMi = placement_i exp(a_i q_i),
    oMi = oMi-1 liMi, g = oMn tool; joint i's world column [p_i x w_i; w_i] with w_i = R_i a_i, then moved into the
    tool frame: J_b column i = [R^T (p_i x w_i - p x w_i); R^T w_i]. ``aligned[i]``: 0, 1, 2 for a joint about its own
    x, y, z (pinocchio's RX, RY, RZ: the rotation's other entries exactly 0 and 1), -1 for any other axis (Rodrigues as
    Eigen's AngleAxis). R_w, p_w: scratch (n,3,3), (n,3).
    """
    n = q.shape[0]
    for i in range(n):
        P = placements[i]
        # exp(a q): Rodrigues as pinocchio's toRotationMatrix, R_q = c I + s [a]x + (1 - c) a a^T
        c, s = math.cos(q[i]), math.sin(q[i])
        k = aligned[i]
        if k == 0:
            b00, b01, b02, b10, b11, b12, b20, b21, b22 = 1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c
        elif k == 1:
            b00, b01, b02, b10, b11, b12, b20, b21, b22 = c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c
        elif k == 2:
            b00, b01, b02, b10, b11, b12, b20, b21, b22 = c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0
        else:
            ux, uy, uz = axes[i, 0], axes[i, 1], axes[i, 2]
            C = 1.0 - c
            b00, b11, b22 = C * ux * ux + c, C * uy * uy + c, C * uz * uz + c
            t = C * ux * uy
            b01, b10 = t - s * uz, t + s * uz
            t = C * ux * uz
            b02, b20 = t + s * uy, t - s * uy
            t = C * uy * uz
            b12, b21 = t - s * ux, t + s * ux
        # liMi = placement_i exp(a q): rotation P.R R_q, translation P.t
        a00 = P[0, 0] * b00 + P[0, 1] * b10 + P[0, 2] * b20
        a01 = P[0, 0] * b01 + P[0, 1] * b11 + P[0, 2] * b21
        a02 = P[0, 0] * b02 + P[0, 1] * b12 + P[0, 2] * b22
        a10 = P[1, 0] * b00 + P[1, 1] * b10 + P[1, 2] * b20
        a11 = P[1, 0] * b01 + P[1, 1] * b11 + P[1, 2] * b21
        a12 = P[1, 0] * b02 + P[1, 1] * b12 + P[1, 2] * b22
        a20 = P[2, 0] * b00 + (P[2, 1] * b10 + P[2, 2] * b20)  # row 2: Eigen's scalar reduction (``_row3``)
        a21 = P[2, 0] * b01 + (P[2, 1] * b11 + P[2, 2] * b21)
        a22 = P[2, 0] * b02 + (P[2, 1] * b12 + P[2, 2] * b22)
        R = R_w[i]
        if i == 0:  # the universe's child: oMi = liMi
            R[0, 0], R[0, 1], R[0, 2] = a00, a01, a02
            R[1, 0], R[1, 1], R[1, 2] = a10, a11, a12
            R[2, 0], R[2, 1], R[2, 2] = a20, a21, a22
            p_w[i, 0], p_w[i, 1], p_w[i, 2] = P[0, 3], P[1, 3], P[2, 3]
        else:  # oMi = oMi-1 liMi
            Rp = R_w[i - 1]
            for r in range(3):
                R[r, 0] = _row3(Rp, r, a00, a10, a20)
                R[r, 1] = _row3(Rp, r, a01, a11, a21)
                R[r, 2] = _row3(Rp, r, a02, a12, a22)
                p_w[i, r] = _row3(Rp, r, P[0, 3], P[1, 3], P[2, 3]) + p_w[i - 1, r]
    # the tool frame: g = oMn tool
    Rn = R_w[n - 1]
    for r in range(3):
        for col in range(4):
            g[r, col] = _row3(Rn, r, tool[0, col], tool[1, col], tool[2, col])
        g[r, 3] += p_w[n - 1, r]
    g[3, 0], g[3, 1], g[3, 2], g[3, 3] = 0.0, 0.0, 0.0, 1.0
    px, py, pz = g[0, 3], g[1, 3], g[2, 3]
    for i in range(n):
        R = R_w[i]
        wx = _row3(R, 0, axes[i, 0], axes[i, 1], axes[i, 2])
        wy = _row3(R, 1, axes[i, 0], axes[i, 1], axes[i, 2])
        wz = _row3(R, 2, axes[i, 0], axes[i, 1], axes[i, 2])
        ox, oy, oz = p_w[i, 0], p_w[i, 1], p_w[i, 2]
        vx, vy, vz = oy * wz - oz * wy, oz * wx - ox * wz, ox * wy - oy * wx  # p_i x w_i: the world column
        vx, vy, vz = vx - (py * wz - pz * wy), vy - (pz * wx - px * wz), vz - (px * wy - py * wx)  # - p x w_i
        for r in range(3):
            J[r, i] = g[0, r] * vx + g[1, r] * vy + g[2, r] * vz
            J[r + 3, i] = g[0, r] * wx + g[1, r] * wy + g[2, r] * wz


@njit(**_JIT)
def hole_depth_lateral(hole_inv, g):
    """(depth, lateral) of the tool point in the hole frame: p = hole^-1 g[:3, 3]; depth = -p_z, lateral = |p_xy|."""
    x, y, z = g[0, 3], g[1, 3], g[2, 3]
    p0 = hole_inv[0, 0] * x + hole_inv[0, 1] * y + hole_inv[0, 2] * z + hole_inv[0, 3]
    p1 = hole_inv[1, 0] * x + hole_inv[1, 1] * y + hole_inv[1, 2] * z + hole_inv[1, 3]
    p2 = hole_inv[2, 0] * x + hole_inv[2, 1] * y + hole_inv[2, 2] * z + hole_inv[2, 3]
    return -p2, math.hypot(p0, p1)


@njit(**_JIT)
def contact_wrench_into(AdT, raw, AdT_bias, AdT_W, g, mg, T):
    """T_e = Ad^T raw - Ad^T bias - Ad^T W R_wt^T m g (``FtProcessor.process``), into T; returns |T_e force|."""
    w0 = g[0, 0] * mg[0] + g[1, 0] * mg[1] + g[2, 0] * mg[2]  # R_wt^T m g
    w1 = g[0, 1] * mg[0] + g[1, 1] * mg[1] + g[2, 1] * mg[2]
    w2 = g[0, 2] * mg[0] + g[1, 2] * mg[1] + g[2, 2] * mg[2]
    for i in range(6):
        s = 0.0
        for j in range(6):
            s += AdT[i, j] * raw[j]
        T[i] = s - AdT_bias[i] - (AdT_W[i, 0] * w0 + AdT_W[i, 1] * w1 + AdT_W[i, 2] * w2)
    return math.sqrt(T[0] * T[0] + T[1] * T[1] + T[2] * T[2])


@njit(**_JIT)
def slew_into(k, target, alpha, lo, hi, damping_factor, d):
    """k <- k + alpha (clip(target, lo, hi) - k) (the arbiter's first-order approach), d = damping_factor sqrt(k)."""
    for i in range(k.shape[0]):
        t = min(max(target[i], lo[i]), hi[i])
        k[i] = k[i] + alpha * (t - k[i])
        d[i] = damping_factor * math.sqrt(k[i])


@njit(**_JIT)
def tool_speed_or_outside(p, lo, hi, J, qdot):
    """-1 if the tool point p left the box [lo, hi], else |J[:3] qdot| (the tool-point speed)."""
    for i in range(3):
        if p[i] < lo[i] or p[i] > hi[i]:
            return -1.0
    s = 0.0
    for i in range(3):
        v = 0.0
        for j in range(qdot.shape[0]):
            v += J[i, j] * qdot[j]
        s += v * v
    return math.sqrt(s)


@njit(**_JIT)
def limiter_step(v_desired, V, V_hard, A, J, Jdt, dt, v, a):
    """``JointLimiter.__call__`` (core.limits), written out: v and a updated in place; True if the command was limited."""
    n = v.shape[0]
    finite = True
    ratio = 0.0
    for i in range(n):
        if not math.isfinite(v_desired[i]):
            finite = False
        else:
            ratio = max(ratio, abs(v_desired[i]) / V[i])
    s = 1.0 if ratio <= 1.0 else 1.0 / ratio
    g = 1.0 / dt
    for i in range(n):  # the gain g closing the velocity error along itself, within A and the jerk-limited brake
        vt = (v_desired[i] if ratio <= 1.0 else v_desired[i] * s) if finite else 0.0
        m = abs(vt - v[i])
        if m > 1e-12:
            g = min(g, A[i] / m)
            g = min(g, 2.0 / (math.sqrt(0.25 * dt * dt + 2.0 * m / J[i]) + 0.5 * dt))
    sigma = 1.0
    for i in range(n):
        vt = (v_desired[i] if ratio <= 1.0 else v_desired[i] * s) if finite else 0.0
        step = abs(g * (vt - v[i]) - a[i])
        if step > Jdt[i]:
            sigma = min(sigma, Jdt[i] / step)
    limited = not finite
    for i in range(n):
        vt = (v_desired[i] if ratio <= 1.0 else v_desired[i] * s) if finite else 0.0
        a_t = g * (vt - v[i])
        an = a[i] + sigma * (a_t - a[i])
        room_up = max(V_hard[i] - v[i], 0.0)
        room_dn = max(V_hard[i] + v[i], 0.0)
        a_hi = 2.0 * room_up / (math.sqrt(dt * dt + 2.0 * room_up / J[i]) + dt)
        a_lo = -2.0 * room_dn / (math.sqrt(dt * dt + 2.0 * room_dn / J[i]) + dt)
        lo = max(a_lo, a[i] - Jdt[i])
        hi = min(a_hi, a[i] + Jdt[i])
        an = min(max(an, lo), hi)
        a[i] = an
        v[i] = v[i] + an * dt
        if finite and v[i] != v_desired[i]:
            limited = True
    return limited


@njit(**_JIT)
def stream_check_feed(v, v_prev, a_prev, V, A, J, h_a, h_j, a_out, peaks):
    """``StreamCheck.feed`` (core.limits), written out: a into a_out, peaks[0..2] raised; (kind, axis, value) of the
    first limit broken in the order velocity, acceleration, jerk (kind -1: none). A non-finite ratio counts as inf."""
    n = v.shape[0]
    m0 = m1 = m2 = 0.0
    i0 = i1 = i2 = 0
    x0 = x1 = x2 = 0.0
    for i in range(n):
        a = (v[i] - v_prev[i]) / h_a
        j = (a - a_prev[i]) / h_j
        a_out[i] = a
        r0, r1, r2 = abs(v[i]) / V[i], abs(a) / A[i], abs(j) / J[i]
        if r0 != r0:
            r0 = math.inf
        if r1 != r1:
            r1 = math.inf
        if r2 != r2:
            r2 = math.inf
        if r0 > m0 or i == 0:
            m0, i0, x0 = r0, i, v[i]
        if r1 > m1 or i == 0:
            m1, i1, x1 = r1, i, a
        if r2 > m2 or i == 0:
            m2, i2, x2 = r2, i, j
    peaks[0], peaks[1], peaks[2] = max(peaks[0], m0), max(peaks[1], m1), max(peaks[2], m2)
    if m0 > 1.0:
        return 0, i0, x0
    if m1 > 1.0:
        return 1, i1, x1
    if m2 > 1.0:
        return 2, i2, x2
    return -1, 0, 0.0


@njit(**_JIT)
def servo_step(v_cmd, applied, applied_prev, room):
    """The emulated servo's cycle (EmulatedController._execute_velocity's reference), in place: applied moves toward
    v_cmd by at most room per joint, applied_prev takes the new applied; (largest requested step / room, largest
    executed step / room)."""
    req = app = 0.0
    for i in range(applied.shape[0]):
        want = v_cmd[i] - applied[i]
        r = abs(want) / room[i]
        if r > req or i == 0:
            req = r
        a = applied[i] + min(max(want, -room[i]), room[i])
        r = abs(a - applied_prev[i]) / room[i]
        if r > app or i == 0:
            app = r
        applied[i] = a
        applied_prev[i] = a
    return req, app


@njit(**_JIT)
def emulator_safety(q, q_min, q_max, f_sensor, xmat, mg):
    """The emulated controller's per-cycle checks (EmulatedController._check_safety and contact_force): (the first
    joint beyond its limits, -1 for none; |F| at the sensor, F = -f_sensor - R_s^T m g, xmat the row-major R_s)."""
    j = -1
    for i in range(q.shape[0]):
        if q[i] < q_min[i] or q[i] > q_max[i]:
            j = i
            break
    F0 = -f_sensor[0] - (xmat[0] * mg[0] + xmat[3] * mg[1] + xmat[6] * mg[2])
    F1 = -f_sensor[1] - (xmat[1] * mg[0] + xmat[4] * mg[1] + xmat[7] * mg[2])
    F2 = -f_sensor[2] - (xmat[2] * mg[0] + xmat[5] * mg[1] + xmat[8] * mg[2])
    return j, math.sqrt(F0 * F0 + F1 * F1 + F2 * F2)


@njit(**_JIT)
def ft_guard_step(raw, T_e, g, prev, p_prev, st, zero_f, zero_t, zero_step, min_f, max_work, k_contact, half_m_dt2):
    """``FtGuard.check`` (control.ft), written out: prev, p_prev and st = [has_prev, has_p, work, step, peak force^2,
    peak tool kinetic energy] updated in place; returns bit 1: the reading fell to zero in one sample, by st[3] N (the
    caller asks the unloaded model), bit 2: pushed (the work beyond max_work + peak^2 / (2 k_contact) + st[5])."""
    out = 0
    if st[0] > 0.0:
        inside = True
        for i in range(6):
            lim = zero_f if i < 3 else zero_t
            if abs(raw[i]) > lim:
                inside = False
        if inside:
            d0, d1, d2 = prev[0] - raw[0], prev[1] - raw[1], prev[2] - raw[2]
            st[3] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if st[3] >= zero_step:
                out |= 1
    for i in range(6):
        prev[i] = raw[i]
    st[0] = 1.0
    f0, f1, f2 = T_e[0], T_e[1], T_e[2]
    f2n = f0 * f0 + f1 * f1 + f2 * f2
    if f2n < min_f * min_f:
        st[2] = 0.0
        st[4] = 0.0
        st[5] = 0.0
    elif st[1] > 0.0:
        if f2n > st[4]:
            st[4] = f2n
        # the wrench's work on the tool over the step, both in tool axes at the tool point: f . R^T dp + tau . dtheta,
        # dtheta = vee(R0^T R - R^T R0) / 2 (the step's small rotation, body axes)
        dx, dy, dz = g[0, 3] - p_prev[0], g[1, 3] - p_prev[1], g[2, 3] - p_prev[2]
        ke = half_m_dt2 * (dx * dx + dy * dy + dz * dz)  # the tool's own kinetic energy: its inertia reads as a load
        if ke > st[5]:
            st[5] = ke
        w = st[2]
        for i in range(3):
            w += T_e[i] * (g[0, i] * dx + g[1, i] * dy + g[2, i] * dz)
        # vee(R0^T R - R^T R0): R0 kept in p_prev[3:12] as p_prev[3 + 3k + i] = R0[k, i]
        r21 = r02 = r10 = 0.0
        for k in range(3):
            b = 3 + 3 * k
            r21 += p_prev[b + 2] * g[k, 1] - p_prev[b + 1] * g[k, 2]
            r02 += p_prev[b + 0] * g[k, 2] - p_prev[b + 2] * g[k, 0]
            r10 += p_prev[b + 1] * g[k, 0] - p_prev[b + 0] * g[k, 1]
        w += 0.5 * (T_e[3] * r21 + T_e[4] * r02 + T_e[5] * r10)
        st[2] = w if w > 0.0 else 0.0
        if st[2] > max_work + 0.5 * st[4] / k_contact + st[5]:
            out |= 2
    for i in range(3):
        p_prev[i] = g[i, 3]
        for k in range(3):
            p_prev[3 + 3 * k + i] = g[k, i]
    st[1] = 1.0
    return out


def _load_numba_without_blas() -> None:
    """numba's CPU target, loaded before the first kernel runs, probes for BLAS by importing scipy.linalg where scipy
    is installed (a few hundred ms of a process's start); these kernels use no BLAS, so the probe is answered
    "absent" for that load only: numba then runs np.correlate/convolve as loops, and imports scipy itself when asked
    to compile code that needs BLAS."""
    probe = "scipy.linalg.cython_blas"
    if "numba.np.arraymath" in sys.modules or probe in sys.modules:
        return
    sys.modules[probe] = None  # an import of it raises ImportError at once, importing nothing
    try:
        importlib.import_module("numba.np.arraymath")  # where the probe is
    finally:
        if sys.modules.get(probe, 0) is None:
            del sys.modules[probe]


def compile_all() -> bool:
    """Compile (or load from cache) every kernel with the runtime's argument types; False without numba."""
    if not AVAILABLE:
        return False
    _load_numba_without_blas()
    g = np.eye(4)
    v6, m6, m3 = np.zeros(6), np.eye(6), np.zeros((3, 3))
    gcev_into(g, g, v6)
    cev_into(g, g, v6)
    elastic_wrench_into(g, g, np.ones(6), v6, m3)
    weyl_margin(m6, m6, 1.0)
    solve_into(m6, v6, np.zeros(6), np.zeros((6, 6)))
    scale_into_limits(np.zeros(6), np.ones(6), np.zeros(6))
    gac_step(g, g, m6, v6, np.ones(6), np.ones(6), np.zeros(6), np.ones(6), np.zeros(6), m3)
    cac_step(g, g, m6, v6, np.ones(6), np.ones(6), np.zeros(6), np.ones(6), np.zeros(6), np.zeros((6, 6)))
    slew_into(np.ones(6), np.ones(6), 0.5, np.zeros(6), np.ones(6), 8.0, np.zeros(6))
    o = np.ones(6)
    limiter_step(np.zeros(6), o, o, o, o, o, 0.008, np.zeros(6), np.zeros(6))
    stream_check_feed(np.zeros(6), np.zeros(6), np.zeros(6), o, o, o, 0.008, 0.008, np.zeros(6), np.zeros(3))
    tool_speed_or_outside(np.zeros(3), -np.ones(3), np.ones(3), m6, v6)
    tool_speed_or_outside(g[:3, 3], -np.ones(3), np.ones(3), m6, v6)  # p as the loop passes it: a column of g
    servo_step(np.zeros(6), np.zeros(6), np.zeros(6), o)
    emulator_safety(np.zeros(6), -o, o, np.zeros(3), np.eye(3).reshape(9), np.zeros(3))
    chain_pose_jacobian(np.zeros(6), np.tile(g, (6, 1, 1)), np.ones((6, 3)), np.arange(-1, 5, dtype=np.int64) % 4 - 1, g,
                        np.zeros((6, 3, 3)), np.zeros((6, 3)), np.zeros((4, 4)), np.zeros((6, 6)))
    hole_depth_lateral(g, g)
    for cartesian in (False, True):
        admittance_tick(cartesian, g, g, m6, v6, np.ones(6), np.ones(6), np.zeros(6), np.ones(6), np.zeros(6), m3,
                        np.zeros((6, 6)), m6, 1.0, True, 0.1, np.zeros(6), np.zeros((6, 6)), np.ones(6))
    contact_wrench_into(m6, v6, v6, np.zeros((6, 3)), g, np.zeros(3), np.zeros(6))
    torque_limit_into(np.zeros(6), np.zeros(6), True, o, o, np.zeros(6))  # (any joint count: the same types)
    torque_within(np.zeros(6), o, np.zeros(6), True, o)
    deepest_penetration(np.zeros((0, 2), np.int32), np.zeros(0), np.zeros(1, np.int32), 0, 1)
    for cartesian in (False, True):
        impedance_tick(cartesian, g, g, m6, np.zeros(6), o, o, np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6), m3,
                       np.zeros((6, 6)))
    ft_guard_step(v6, v6, g, np.zeros(6), np.zeros(12), np.zeros(6), 0.25, 0.02, 1.0, 1.0, 0.02, 2e4, 1.0)
    return True
