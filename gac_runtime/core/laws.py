"""The laws: discrete admittance (GAC, CAC) for velocity-servoed arms, and the torque laws (GIC, CIC) of the simulation study.

Admittance, the geometric law (GAC) of the hardware section and the Cartesian baseline (CAC):

GAC (eq. desired_admittance, discretized as in the hardware section), body frame:
    V_b(k+1) = V_b(k) + dt M^-1 (T_e(k) - f_G(k) - K_d V_b(k)),   qdot_d = J_b^-1 V_b(k+1)
CAC (eq. conventional_impedance written as an admittance), world axes at the tool point:
    V_s(k+1) = V_s(k) + dt M^-1 (T_e^s(k) - K_C e_C(k) - K_d V_s(k)), qdot_d = J_s^-1 V_s(k+1)

Both take the same inputs each tick: tool pose g, goal g_d, the body Jacobian J_b, the external wrench on
the tool in tool (body) axes, and the stiffness/damping diagonals. J_b^-1 is a damped least-squares
inverse that only damps near singularities; joint-velocity limits scale the whole command uniformly
(direction kept) and the twist state is scaled with it, so the law does not wind up against the limit.

Impedance (torque), for torque-driven arms, g_d fixed (eq. control_law_mod and eq. conventional_impedance):
    GIC: T = J_b^T (-f_G - K_d V_b) + G(q),       V_b = J_b qdot
    CIC: T = J_s^T (-K_C e_C - K_d V_s) + G(q),   V_s = J_s qdot
with J_s = blkdiag(R, R) J_b (world axes at the tool point, as CAC) and G(q) the model's gravity torques. The
contact acts on the arm itself: the measured wrench does not enter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gac_runtime.core import geometry as G
from gac_runtime.core import kernels as K
from gac_runtime.core.limits import DlsParams, dls_inverse_apply, scale_to_limits

LAWS = ("gac", "cac", "gic", "cic")
ACTUATION = {"gac": "velocity", "cac": "velocity", "gic": "torque", "cic": "torque"}  # what each law commands


@dataclass(slots=True)
class LawOutput:
    """What one tick of a law produced."""

    qdot: np.ndarray  # joint-velocity command after limits, rad/s
    V: np.ndarray  # twist state after the update (body for GAC, world axes for CAC)
    wrench: np.ndarray  # elastic wrench used: f_G (GAC) or K_C e_C (CAC)
    scale: float  # joint-velocity scaling applied, 1.0 = none
    sigma_min: float  # smallest singular value of the Jacobian used
    damped: bool  # True when the DLS damping was active


def discrete_spectral_radius(m: float, k: float, d: float, dt: float) -> float:
    """Spectral radius of one axis of the discrete law closed through an ideal velocity-tracking arm.

    State [x, V]: V' = V + dt/m (-k x - d V), x' = x + dt V'. The law is stable for radius < 1.
    """
    return float(discrete_spectral_radii(m, k, d, dt))


def discrete_spectral_radii(m: float, k, d, dt: float) -> np.ndarray:
    """``discrete_spectral_radius`` over arrays of k and d (broadcast together), in one eigvals call."""
    k, d = np.broadcast_arrays(np.asarray(k, dtype=float), np.asarray(d, dtype=float))
    a = dt / m
    A = np.empty(k.shape + (2, 2))
    A[..., 0, 0], A[..., 0, 1], A[..., 1, 0], A[..., 1, 1] = 1.0 - dt * a * k, dt * (1.0 - a * d), -a * k, 1.0 - a * d
    return np.abs(np.linalg.eigvals(A)).max(axis=-1)


class AdmittanceLaw:
    """State and parameters common to both laws. Use ``make_law`` or a subclass.

    ``fast``: the compiled kernels (core.kernels) compute the same tick (to 1e-12, tests/test_fast_path.py): an LU
    solve (more than six joints: the least-norm solve by QR) while Weyl's bound keeps sigma_min above the DLS
    threshold, the SVD near it and every ``SVD_EVERY`` ticks.
    """

    name = "base"
    actuation = "velocity"
    SVD_EVERY = 16

    def __init__(self, M, dt: float, qdot_max, dls: DlsParams = DlsParams(), fast: bool = False):
        M = np.asarray(M, dtype=float)
        if M.shape != (6,) or not np.all(np.isfinite(M)) or np.any(M <= 0.0):
            raise ValueError(f"M: expected 6 positive inertia values [kg x3, kg m^2 x3], got {M.tolist()}")
        if not (np.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt: must be > 0 s, got {dt}")
        qdot_max = np.asarray(qdot_max, dtype=float)
        if qdot_max.ndim != 1 or np.any(qdot_max <= 0.0):
            raise ValueError(f"qdot_max: expected positive joint speed limits, got {qdot_max.tolist()}")
        self.M = M
        self._dt_Minv = dt / M
        self.dt = float(dt)
        self.qdot_max = qdot_max
        self.dls = dls
        self.V = np.zeros(6)
        n = len(qdot_max)
        self.fast = bool(fast and K.AVAILABLE and n >= 6)  # six joints: an LU solve; more: the least-norm solve
        self._f, self._A, self._x, self._J = np.zeros(6), np.zeros((3, 3)), np.zeros(n), np.zeros((6, n))
        self._LU = np.zeros((6, 6) if n == 6 else (n + 7, 6))  # the solve's scratch (more joints: R, Q, y)
        self._J_ref, self._sigma_ref, self._since_svd = np.zeros((6, n)), -1.0, 0
        self.svd_ticks = self.lu_ticks = self.svd_refreshes = 0

    def reset(self, V=None) -> None:
        """Zero (or set) the twist state, e.g. at the start of an episode."""
        self.V = np.zeros(6) if V is None else np.array(V, dtype=float)
        self._sigma_ref, self._since_svd = -1.0, 0  # the fast path's first tick takes the SVD

    def _integrate(self, T_e: np.ndarray, f: np.ndarray, d: np.ndarray) -> None:
        # V(k+1) = V(k) + dt M^-1 (T_e(k) - f(k) - K_d V(k))
        self.V = self.V + self._dt_Minv * (T_e - f - d * self.V)

    def _command(self, J: np.ndarray, f: np.ndarray) -> LawOutput:
        qdot, s_min, damped = dls_inverse_apply(J, self.V, self.dls)
        qdot, scale = scale_to_limits(qdot, self.qdot_max)
        if scale < 1.0:
            self.V = self.V * scale  # anti-windup: the state follows what is actually commanded
        return LawOutput(qdot=qdot, V=self.V, wrench=f, scale=scale, sigma_min=s_min, damped=damped)

    def _step_fast(self, g, g_d, J_b, T_e_b, k, d) -> LawOutput:
        """``step`` on the kernels: the update and qdot = J^-1 V by LU in one pass while provably undamped
        (``K.admittance_tick``), else the DLS of the reference on the updated V."""
        V, x = self.V, self._x
        bound, scale = K.admittance_tick(self._cartesian, g, g_d, J_b, T_e_b, k, d, V, self._dt_Minv, self._f, self._A,
                                         self._J, self._J_ref, self._sigma_ref, self._since_svd < self.SVD_EVERY,
                                         self.dls.sigma_threshold, x, self._LU, self.qdot_max)
        if bound >= 0.0:
            self._since_svd += 1
            self.lu_ticks += 1
            s_min, damped = bound, False  # a lower bound on sigma_min: no damping below it
        else:
            qd, s_min, damped = dls_inverse_apply(self._J if self._cartesian else J_b, V, self.dls)
            x[:] = qd
            self._J_ref[:] = J_b
            self._sigma_ref, self._since_svd = s_min, 0
            self.svd_ticks += 1
            scale = K.scale_into_limits(x, self.qdot_max, V)
        return LawOutput(qdot=x.copy(), V=V.copy(), wrench=self._f.copy(), scale=scale, sigma_min=s_min, damped=damped)

    def refresh_reference(self, J_b: np.ndarray) -> None:
        """The fast path's Weyl reference: sigma_min of this J_b (the last tick's), by SVD, unless just taken; the next
        tick's bound then needs no SVD of its own. Commands stay the reference's (to the round-off of an LU solve
        against the SVD, 1e-12; tests/test_fast_path.py): the bound holds from any reference whose sigma_min is known,
        and a tick still takes the SVD when the bound does not prove sigma_min above the DLS threshold."""
        if self.fast and (self._since_svd > 0 or self._sigma_ref < 0.0):  # not just taken (a repeated rehearsal)
            self._sigma_ref = float(np.linalg.svd(J_b, compute_uv=False)[-1])
            self._J_ref[:] = J_b
            self._since_svd = 0
            self.svd_refreshes += 1

    def rescale(self, qdot: np.ndarray, s: float) -> np.ndarray:
        """Scale the command just produced by s <= 1 (a safety limit); the twist state follows (no wind-up)."""
        self.V = self.V * s
        return qdot * s

    def follow(self, J_b: np.ndarray, g: np.ndarray, qdot: np.ndarray) -> None:
        """The twist state becomes what the joints were actually commanded (V = J qdot in this law's frame)."""
        raise NotImplementedError

    def error(self, g: np.ndarray, g_d: np.ndarray) -> np.ndarray:
        """The error vector this law's frame goes with (e_G or e_C)."""
        raise NotImplementedError

    def step(self, g, g_d, J_b, T_e_b, k, d) -> LawOutput:
        """One tick. g, g_d: 4x4; J_b: 6xn; T_e_b: external wrench on the tool, tool axes; k, d: 6-vectors."""
        raise NotImplementedError


class GeometricAdmittance(AdmittanceLaw):
    """GAC: the geometric admittance law in the end-effector body frame (eq. desired_admittance)."""

    name = "gac"
    _cartesian = False  # the fast path's kernel: GAC's update

    def error(self, g, g_d):
        return G.gcev(g, g_d, check=False)

    def follow(self, J_b, g, qdot) -> None:
        self.V = J_b @ qdot

    def step(self, g, g_d, J_b, T_e_b, k, d) -> LawOutput:
        """V_b(k+1) = V_b(k) + dt M^-1 (T_e - f_G - K_d V_b), qdot_d = J_b^-1 V_b(k+1) (eq. desired_admittance)."""
        if self.fast:
            return self._step_fast(g, g_d, J_b, T_e_b, k, d)
        f = G.elastic_wrench(g, g_d, k[:3], k[3:], check=False)
        self._integrate(T_e_b, f, d)
        return self._command(J_b, f)


class CartesianAdmittance(AdmittanceLaw):
    """CAC: the same admittance in world axes at the tool point, with e_C and J_s (eq. conventional_impedance)."""

    name = "cac"
    _cartesian = True  # the fast path's kernel: CAC's update, J_s

    def error(self, g, g_d):
        return G.cev(g, g_d, check=False)

    def follow(self, J_b, g, qdot) -> None:
        R = g[:3, :3]
        V_b = J_b @ qdot
        self.V = np.concatenate((R @ V_b[:3], R @ V_b[3:]))

    def step(self, g, g_d, J_b, T_e_b, k, d) -> LawOutput:
        """V_s(k+1) = V_s(k) + dt M^-1 (T_e^s - K_C e_C - K_d V_s), qdot_d = J_s^-1 V_s(k+1)."""
        if self.fast:  # the same in the kernel; sigma(J_s) = sigma(J_b) (R is orthogonal): Weyl's bound on J_b
            return self._step_fast(g, g_d, J_b, T_e_b, k, d)
        R = g[:3, :3]
        # J_s = blkdiag(R, R) J_b and T_e^s = blkdiag(R, R) T_e^b: both at the tool point, world axes
        J_s = np.empty_like(J_b)
        J_s[:3] = R @ J_b[:3]
        J_s[3:] = R @ J_b[3:]
        T_e_s = np.concatenate((R @ T_e_b[:3], R @ T_e_b[3:]))
        f = G.cartesian_wrench(g, g_d, k, check=False)
        self._integrate(T_e_s, f, d)
        return self._command(J_s, f)


@dataclass(slots=True)
class TorqueOutput:
    """What one tick of a torque law produced."""

    tau: np.ndarray  # joint torques, N m, gravity included
    wrench: np.ndarray  # elastic wrench used: f_G (GIC) or K_C e_C (CIC)
    V: np.ndarray  # the measured twist the damping acted on (body for GIC, world axes for CIC)


class ImpedanceLaw:
    """A torque law; stateless from tick to tick (``reset`` is there for the loop's sake).

    ``fast``: the compiled kernel (``core.kernels.impedance_tick``) computes the same torques (to 1e-12,
    tests/test_fast_path.py) for any joint count.
    """

    name = "base"
    actuation = "torque"
    _cartesian = False

    def __init__(self, fast: bool = False):
        self.fast = bool(fast and K.AVAILABLE)
        self._A, self._J_s, self._qdot = np.zeros((3, 3)), None, None  # the kernel's scratch

    def reset(self, V=None) -> None:
        """Nothing to reset: the law has no state."""

    def error(self, g: np.ndarray, g_d: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def torque(self, g, g_d, J_b, qdot, k, d, gravity) -> TorqueOutput:
        raise NotImplementedError

    def _torque_fast(self, g, g_d, J_b, qdot, k, d, gravity) -> TorqueOutput:
        """``torque`` on the kernel, into new output arrays (a tick's outputs outlive it in the recording)."""
        n = J_b.shape[1]
        if self._qdot is None or self._qdot.shape[0] != n:
            self._J_s, self._qdot = np.zeros((6, n)), np.zeros(n)
        self._qdot[:] = qdot  # one array type for the kernel, whatever the link decoded into
        tau, f, V = np.empty(n), np.empty(6), np.empty(6)
        K.impedance_tick(self._cartesian, g, g_d, J_b, self._qdot, k, d, gravity, tau, f, V, self._A, self._J_s)
        return TorqueOutput(tau=tau, wrench=f, V=V)


class GeometricImpedance(ImpedanceLaw):
    """GIC: the geometric impedance law in the end-effector body frame (eq. control_law_mod)."""

    name = "gic"

    def error(self, g, g_d):
        return G.gcev(g, g_d, check=False)

    def torque(self, g, g_d, J_b, qdot, k, d, gravity) -> TorqueOutput:
        """T = J_b^T (-f_G - K_d V_b) + G(q), V_b = J_b qdot (eq. control_law_mod)."""
        if self.fast:
            return self._torque_fast(g, g_d, J_b, qdot, k, d, gravity)
        V_b = J_b @ qdot
        f = G.elastic_wrench(g, g_d, k[:3], k[3:], check=False)
        return TorqueOutput(tau=J_b.T @ (-f - d * V_b) + gravity, wrench=f, V=V_b)


class CartesianImpedance(ImpedanceLaw):
    """CIC: the Cartesian impedance baseline with e_C and J_s (eq. conventional_impedance)."""

    name = "cic"
    _cartesian = True

    def error(self, g, g_d):
        return G.cev(g, g_d, check=False)

    def torque(self, g, g_d, J_b, qdot, k, d, gravity) -> TorqueOutput:
        """T = J_s^T (-K_C e_C - K_d V_s) + G(q), V_s = J_s qdot (eq. conventional_impedance)."""
        if self.fast:
            return self._torque_fast(g, g_d, J_b, qdot, k, d, gravity)
        R = g[:3, :3]
        J_s = np.empty_like(J_b)
        J_s[:3] = R @ J_b[:3]
        J_s[3:] = R @ J_b[3:]
        V_s = J_s @ qdot
        f = G.cartesian_wrench(g, g_d, k, check=False)
        return TorqueOutput(tau=J_s.T @ (-f - d * V_s) + gravity, wrench=f, V=V_s)


def make_law(name: str, M, dt: float, qdot_max, dls: DlsParams = DlsParams(), fast: bool = False) -> AdmittanceLaw | ImpedanceLaw:
    """Build the law named 'gac' (geometric admittance, body frame), 'cac' (Cartesian admittance, world axes), or the
    torque laws 'gic' / 'cic' (their impedance counterparts; M, dls and qdot_max do not enter them); ``fast``: the
    compiled kernels."""
    if name == "gac":
        return GeometricAdmittance(M, dt, qdot_max, dls, fast)
    if name == "cac":
        return CartesianAdmittance(M, dt, qdot_max, dls, fast)
    if name == "gic":
        return GeometricImpedance(fast)
    if name == "cic":
        return CartesianImpedance(fast)
    raise ValueError(f"law: expected one of {LAWS}, got {name!r}")
