"""SE(3) geometry of the paper: hat/vee, adjoint, exp/log, the error vectors and elastic wrenches.

Conventions (as in the paper):
- a pose is a 4x4 homogeneous matrix g = (R, p) in SE(3), mapping body to spatial coordinates;
- twists and wrenches are 6-vectors ordered [linear; angular];
- gains ``Kp``, ``KR`` are 3x3 symmetric positive definite matrices or 3-vectors (diagonal).

Every public function validates its inputs and raises ``ValueError`` naming the argument
and what was wrong. Hot-path callers that already hold valid data pass ``check=False``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "hat",
    "vee",
    "adjoint",
    "se3_inverse",
    "make_pose",
    "exp_so3",
    "log_so3",
    "exp_se3",
    "log_se3",
    "gcev",
    "cev",
    "elastic_wrench",
    "cartesian_wrench",
    "velocity_error",
    "check_se3",
    "rotation_angle",
    "rotation_rpy",
    "rpy_from_rotation",
]

_ORTHO_TOL = 1e-6
_SMALL = 1e-8


# ----------------------------------------------------------------------------- validation


def _vector(x, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected a {n}-vector, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains non-finite values {a.tolist()}")
    return a


def check_se3(g, name: str = "g") -> np.ndarray:
    """Return ``g`` as a float 4x4 array, or raise ValueError if it is not in SE(3)."""
    a = np.asarray(g, dtype=float)
    if a.shape != (4, 4):
        raise ValueError(f"{name}: expected a 4x4 homogeneous matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains non-finite values")
    if not np.allclose(a[3], (0.0, 0.0, 0.0, 1.0), atol=_ORTHO_TOL):
        raise ValueError(f"{name}: bottom row must be [0, 0, 0, 1], got {a[3].tolist()}")
    R = a[:3, :3]
    err = np.abs(R.T @ R - np.eye(3)).max()
    if err > _ORTHO_TOL:
        raise ValueError(f"{name}: rotation block is not orthonormal (max |R^T R - I| = {err:.3g})")
    if np.linalg.det(R) <= 0.0:
        raise ValueError(f"{name}: rotation block has determinant <= 0 (a reflection, not a rotation)")
    return a


def _gain(K, name: str) -> np.ndarray:
    """A stiffness gain as given: a positive 3-vector (diagonal) or an SPD 3x3 matrix."""
    a = np.asarray(K, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains non-finite values")
    if a.shape == (3,):
        if np.any(a <= 0.0):
            raise ValueError(f"{name}: diagonal gains must be > 0, got {a.tolist()}")
        return a
    if a.shape == (3, 3):
        if not np.allclose(a, a.T, atol=1e-9 * max(1.0, np.abs(a).max())):
            raise ValueError(f"{name}: gain matrix must be symmetric")
        if np.linalg.eigvalsh(a).min() <= 0.0:
            raise ValueError(f"{name}: gain matrix must be positive definite")
        return a
    raise ValueError(f"{name}: expected a 3-vector (diagonal) or a 3x3 matrix, got shape {a.shape}")


def _apply(K: np.ndarray, x: np.ndarray) -> np.ndarray:
    return K * x if K.ndim == 1 else K @ x


# ----------------------------------------------------------------------------- so(3) / se(3)


def hat(x) -> np.ndarray:
    """Hat map: a 3-vector to so(3) (3x3 skew), a 6-vector [v; w] to se(3) (4x4)."""
    a = np.asarray(x, dtype=float)
    if a.shape == (3,):
        return np.array(((0.0, -a[2], a[1]), (a[2], 0.0, -a[0]), (-a[1], a[0], 0.0)))
    if a.shape == (6,):
        X = np.zeros((4, 4))
        X[:3, :3] = hat(a[3:])
        X[:3, 3] = a[:3]
        return X
    raise ValueError(f"hat: expected a 3-vector or a 6-vector, got shape {a.shape}")


def vee(X) -> np.ndarray:
    """Vee map, inverse of ``hat``: so(3) to a 3-vector, se(3) to a 6-vector [v; w]."""
    a = np.asarray(X, dtype=float)
    if a.shape == (3, 3):
        return np.array((a[2, 1], a[0, 2], a[1, 0]))
    if a.shape == (4, 4):
        return np.array((a[0, 3], a[1, 3], a[2, 3], a[2, 1], a[0, 2], a[1, 0]))
    raise ValueError(f"vee: expected a 3x3 or 4x4 matrix, got shape {a.shape}")


def _vee3(A: np.ndarray) -> np.ndarray:
    return np.array((A[2, 1], A[0, 2], A[1, 0]))


def make_pose(R=None, p=None) -> np.ndarray:
    """Build g = (R, p); missing parts are identity / zero."""
    g = np.eye(4)
    if R is not None:
        g[:3, :3] = R
    if p is not None:
        g[:3, 3] = p
    return check_se3(g, "make_pose")


def adjoint(g, *, check: bool = True) -> np.ndarray:
    """Adjoint Ad_g = [[R, p^R], [0, R]] for twists ordered [v; w] (eq. velocity_error)."""
    if check:
        g = check_se3(g)
    R, p = g[:3, :3], g[:3, 3]
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[3:, 3:] = R
    Ad[:3, 3:] = hat(p) @ R
    return Ad


def se3_inverse(g, *, check: bool = True) -> np.ndarray:
    """g^-1 = (R^T, -R^T p)."""
    if check:
        g = check_se3(g)
    R, p = g[:3, :3], g[:3, 3]
    gi = np.eye(4)
    gi[:3, :3] = R.T
    gi[:3, 3] = -R.T @ p
    return gi


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll): fixed-axis x-y-z roll, pitch, yaw in rad."""
    return exp_so3([0.0, 0.0, yaw]) @ exp_so3([0.0, pitch, 0.0]) @ exp_so3([roll, 0.0, 0.0])


def rpy_from_rotation(R) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in rad with R = Rz(yaw) Ry(pitch) Rx(roll): the inverse of ``rotation_rpy``."""
    R = np.asarray(R, dtype=float)
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    if abs(R[2, 0]) < 1.0 - 1e-12:
        return float(np.arctan2(R[2, 1], R[2, 2])), pitch, float(np.arctan2(R[1, 0], R[0, 0]))
    return float(np.arctan2(-R[1, 2], R[1, 1])), pitch, 0.0  # gimbal lock: yaw folded into roll


def rotation_angle(R) -> float:
    """Angle of rotation of R in [0, pi]."""
    R = np.asarray(R, dtype=float)
    # atan2 of (sin, cos) stays accurate near 0 and near pi, where arccos of the trace does not
    s = 0.5 * np.linalg.norm(_vee3(R - R.T))
    c = 0.5 * (np.trace(R) - 1.0)
    return float(np.arctan2(s, c))


def exp_so3(w) -> np.ndarray:
    """Rodrigues: exp of the so(3) element w^."""
    w = _vector(w, 3, "w")
    th = float(np.linalg.norm(w))
    W = hat(w)
    if th < _SMALL:
        return np.eye(3) + W + 0.5 * W @ W
    return np.eye(3) + (np.sin(th) / th) * W + ((1.0 - np.cos(th)) / th**2) * (W @ W)


def log_so3(R) -> np.ndarray:
    """Logarithm of a rotation as a 3-vector w with |w| in [0, pi]; stable near 0 and near pi."""
    R = np.asarray(R, dtype=float)
    th = rotation_angle(R)
    if th < 1e-6:
        # first-order: R - R^T = 2 w^
        return 0.5 * _vee3(R - R.T)
    if np.pi - th > 1e-4:
        return th / (2.0 * np.sin(th)) * _vee3(R - R.T)
    # near pi: the symmetric part carries the axis, R = I + (1-c) (n n^T - I) + s n^
    B = 0.5 * (R + R.T) - np.cos(th) * np.eye(3)  # = (1 - cos th) n n^T
    i = int(np.argmax(np.diag(B)))
    n = B[:, i] / np.sqrt(B[i, i] * (1.0 - np.cos(th)))
    n /= np.linalg.norm(n)
    # the skew part gives the sign: (R - R^T)^v = 2 sin(th) n
    if np.dot(n, _vee3(R - R.T)) < 0.0:
        n = -n
    return th * n


def _left_jacobian_inv(w: np.ndarray) -> np.ndarray:
    th = float(np.linalg.norm(w))
    W = hat(w)
    if th < 1e-6:
        return np.eye(3) - 0.5 * W + (1.0 / 12.0) * (W @ W)
    half = 0.5 * th
    coef = (1.0 - half * np.cos(half) / np.sin(half)) / th**2
    return np.eye(3) - 0.5 * W + coef * (W @ W)


def exp_se3(xi) -> np.ndarray:
    """exp of the se(3) element xi^, xi = [v; w]."""
    xi = _vector(xi, 6, "xi")
    v, w = xi[:3], xi[3:]
    th = float(np.linalg.norm(w))
    W = hat(w)
    if th < _SMALL:
        V = np.eye(3) + 0.5 * W + (1.0 / 6.0) * (W @ W)
    else:
        V = np.eye(3) + ((1.0 - np.cos(th)) / th**2) * W + ((th - np.sin(th)) / th**3) * (W @ W)
    g = np.eye(4)
    g[:3, :3] = exp_so3(w)
    g[:3, 3] = V @ v
    return g


def log_se3(g, *, check: bool = True) -> np.ndarray:
    """Logarithm of g as a twist [v; w] with |w| in [0, pi]."""
    if check:
        g = check_se3(g)
    w = log_so3(g[:3, :3])
    v = _left_jacobian_inv(w) @ g[:3, 3]
    return np.concatenate((v, w))


# ----------------------------------------------------------------------------- error vectors


def gcev(g, g_d, *, check: bool = True) -> np.ndarray:
    """GCEV e_G = [R^T (p - p_d); (R_d^T R - R^T R_d)^v] (eq. eg)."""
    if check:
        g, g_d = check_se3(g, "g"), check_se3(g_d, "g_d")
    R, p = g[:3, :3], g[:3, 3]
    R_d, p_d = g_d[:3, :3], g_d[:3, 3]
    A = R_d.T @ R
    e = np.empty(6)
    e[:3] = R.T @ (p - p_d)
    e[3:] = _vee3(A - A.T)
    return e


def cev(g, g_d, *, check: bool = True) -> np.ndarray:
    """Cartesian error e_C = [p - p_d; sum_i r_di x r_i] (the CIC benchmark's error vector)."""
    if check:
        g, g_d = check_se3(g, "g"), check_se3(g_d, "g_d")
    R, R_d = g[:3, :3], g_d[:3, :3]
    e = np.empty(6)
    e[:3] = g[:3, 3] - g_d[:3, 3]
    # sum of column cross products, written out: sum_i r_di x r_i = (R R_d^T - R_d R^T)^v
    B = R @ R_d.T
    e[3:] = _vee3(B - B.T)
    return e


def elastic_wrench(g, g_d, Kp, KR, *, check: bool = True) -> np.ndarray:
    """Elastic wrench f_G = [R^T R_d Kp R_d^T (p - p_d); (KR R_d^T R - R^T R_d KR)^v] (eq. geometric_elastic)."""
    if check:
        g, g_d = check_se3(g, "g"), check_se3(g_d, "g_d")
        Kp, KR = _gain(Kp, "Kp"), _gain(KR, "KR")
    else:
        Kp, KR = np.asarray(Kp, dtype=float), np.asarray(KR, dtype=float)
    R, p = g[:3, :3], g[:3, 3]
    R_d, p_d = g_d[:3, :3], g_d[:3, 3]
    A = R_d.T @ R
    f = np.empty(6)
    f[:3] = A.T @ _apply(Kp, R_d.T @ (p - p_d))
    KA = KR[:, None] * A if KR.ndim == 1 else KR @ A
    f[3:] = _vee3(KA - KA.T)  # (KR A)^T = A^T KR = R^T R_d KR for symmetric KR
    return f


def cartesian_wrench(g, g_d, K_C, *, check: bool = True) -> np.ndarray:
    """Cartesian elastic wrench K_C e_C, spatial axes at the tool point (eq. conventional_impedance).

    ``K_C`` is blkdiag(K_Cp, K_CR): a 6-vector (diagonal) or a 6x6 matrix.
    """
    K = np.asarray(K_C, dtype=float)
    if check:
        if K.shape not in ((6,), (6, 6)):
            raise ValueError(f"K_C: expected a 6-vector (diagonal) or a 6x6 matrix, got shape {K.shape}")
        if not np.all(np.isfinite(K)):
            raise ValueError("K_C: contains non-finite values")
        if K.ndim == 1 and np.any(K <= 0.0):
            raise ValueError(f"K_C: diagonal gains must be > 0, got {K.tolist()}")
    e = cev(g, g_d, check=check)
    return K * e if K.ndim == 1 else K @ e


def velocity_error(V_b, V_d_b, g, g_d, *, check: bool = True) -> np.ndarray:
    """e_V = V^b - Ad_{g_ed} V_d^b with g_ed = g^-1 g_d (eq. velocity_error)."""
    if check:
        V_b, V_d_b = _vector(V_b, 6, "V_b"), _vector(V_d_b, 6, "V_d_b")
        g, g_d = check_se3(g, "g"), check_se3(g_d, "g_d")
    g_ed = se3_inverse(g, check=False) @ g_d
    return np.asarray(V_b, dtype=float) - adjoint(g_ed, check=False) @ np.asarray(V_d_b, dtype=float)
