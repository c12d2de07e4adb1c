"""Joint-command limits: damped least-squares inversion and uniform speed scaling (direction kept).

One home for both: the laws use them on q̇_d = J⁻¹ V, every robot link uses ``scale_to_limits`` on what it sends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gac_runtime.common.objects import shallow_copy
from gac_runtime.core import kernels as K


@dataclass(frozen=True)
class DlsParams:
    """Damped least squares: no damping while sigma_min >= sigma_threshold, up to lambda_max at sigma_min = 0."""

    sigma_threshold: float = 0.02
    lambda_max: float = 0.05


def dls_inverse_apply(J: np.ndarray, V: np.ndarray, params: DlsParams) -> tuple[np.ndarray, float, bool]:
    """qdot = J^+ V with singular-value-dependent damping; returns (qdot, sigma_min, damped)."""
    U, s, Vt = np.linalg.svd(J)
    s_min = float(s[-1])
    if s_min >= params.sigma_threshold:
        lam2 = 0.0
    else:
        lam2 = params.lambda_max**2 * (1.0 - (s_min / params.sigma_threshold) ** 2)
    inv = s / (s * s + lam2)
    return Vt[: s.shape[0]].T @ (inv * (U.T @ V)), s_min, lam2 > 0.0  # n > 6: the minimum-norm solution


def scale_to_limits(qdot, qdot_max: np.ndarray) -> tuple[np.ndarray, float]:
    """Uniformly scale qdot so that |qdot_i| <= qdot_max_i for all i; returns (qdot, scale).

    A non-finite command becomes zero (scale 0.0): nothing that is not a number leaves for a robot.
    """
    qdot = np.asarray(qdot, dtype=float)
    if qdot.shape != qdot_max.shape:
        raise ValueError(f"qdot: expected {qdot_max.shape[0]} values, got shape {qdot.shape}")
    if not np.all(np.isfinite(qdot)):
        return np.zeros_like(qdot_max), 0.0
    ratio = float(np.max(np.abs(qdot) / qdot_max))
    if ratio <= 1.0:
        return qdot, 1.0
    s = 1.0 / ratio
    return qdot * s, s


@dataclass(frozen=True)
class JointLimits:
    """Per-axis limits of a joint-velocity stream: velocity (rad/s), acceleration (rad/s²), jerk (rad/s³)."""

    velocity: tuple[float, ...]
    acceleration: tuple[float, ...]
    jerk: tuple[float, ...]

    def __post_init__(self):
        n = len(self.velocity)
        for name in ("velocity", "acceleration", "jerk"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise ValueError(f"{name}: expected {n} finite limits > 0, got {list(getattr(self, name))}")

    def scaled(self, velocity: float = 1.0, acceleration: float = 1.0, jerk: float = 1.0) -> JointLimits:
        return JointLimits(tuple(v * velocity for v in self.velocity), tuple(a * acceleration for a in self.acceleration),
                           tuple(j * jerk for j in self.jerk))


class JointLimiter:
    """Shapes a joint-velocity command stream into velocity, acceleration and jerk limits, from rest to rest.

    Each tick the desired velocity is first scaled uniformly into the velocity limits (direction kept). The
    acceleration then heads for the one that closes the remaining velocity error e along e itself, as fast
    as the limits allow: a_t = g e with one gain g for all axes, g <= 1/dt, g|e_i| <= A_i and small enough that
    a jerk-limited ramp-down from a_t ends at the target (no overshoot). The step towards a_t is itself one
    scale sigma for all axes, so that no axis changes its acceleration by more than J_i dt. Every command
    therefore keeps |v_i| <= V_i, |a_i| <= A_i and |a_i - a_prev_i| <= J_i dt; a stop (target 0) decelerates
    along the same rules, and ``at_rest`` says when a last command of zero may follow without a step.
    """

    # the velocity target stays this far inside V: the shared step sigma can lag one axis's ramp-down a little
    VELOCITY_MARGIN = 0.95
    _TIGHT = 1.0 - 1e-9  # floating-point headroom on the acceleration and jerk bounds

    def __init__(self, limits: JointLimits, dt: float):
        self.limits = limits
        self.dt = float(dt)
        self.V_hard = np.asarray(limits.velocity, dtype=float) * self._TIGHT
        self.V = self.V_hard * self.VELOCITY_MARGIN
        self.A = np.asarray(limits.acceleration, dtype=float) * self._TIGHT
        self.J = np.asarray(limits.jerk, dtype=float) * self._TIGHT
        self.Jdt = self.J * self.dt
        self.reset()

    def reset(self, v=None) -> None:
        """At rest (or at velocity v with zero acceleration): where the stream starts."""
        self.v = np.zeros_like(self.V) if v is None else np.asarray(v, dtype=float).copy()
        self.a = np.zeros_like(self.V)
        self.limited = False

    @property
    def at_rest(self) -> bool:
        """Standing still, with an acceleration a zero command can follow within the jerk limit."""
        return bool(np.all(np.abs(self.v) <= 1e-9) and np.all(np.abs(self.a) <= self.Jdt))

    fast = K.AVAILABLE  # the same step compiled (core.kernels.limiter_step; tests/test_fast_path.py holds them equal)

    def __call__(self, v_desired) -> np.ndarray:
        """The velocity to send this tick for the desired one (non-finite desires are a stop)."""
        if self.fast:
            vd = np.asarray(v_desired, dtype=float)
            if vd.shape != self.V.shape:
                raise ValueError(f"qdot: expected {self.V.shape[0]} values, got shape {vd.shape}")
            self.v, self.a = self.v.copy(), self.a.copy()  # new arrays: what earlier ticks returned keeps its values
            self.limited = K.limiter_step(vd, self.V, self.V_hard, self.A, self.J, self.Jdt, self.dt, self.v, self.a)
            return self.v.copy()
        return self.reference(v_desired)

    def rehearse(self, v_desired) -> np.ndarray:
        """``__call__`` itself on a shallow copy of this limiter (its state stays: ``__call__`` replaces v and a, never
        writes into them): the tick's own code warm before the tick (loop.rehearse_s). Returns what it would send."""
        return shallow_copy(self)(v_desired)

    def reference(self, v_desired) -> np.ndarray:
        """``__call__`` in numpy: the readable statement of the rules above."""
        v_t, _ = scale_to_limits(v_desired, self.V)
        dt = self.dt
        e = v_t - self.v
        mag = np.abs(e)
        moving = mag > 1e-12
        g = 1.0 / dt
        if np.any(moving):
            m = mag[moving]
            J = self.J[moving]
            # the largest |a| from which a jerk-limited ramp to zero acceleration still stops at the target:
            # a^2 / (2J) + a dt / 2 = |e|, i.e. a = 2|e| / (sqrt(dt^2/4 + 2|e|/J) + dt/2) (no cancellation at small |e|)
            g_brake = 2.0 / (np.sqrt(0.25 * dt * dt + 2.0 * m / J) + 0.5 * dt)
            g = min(g, float(np.min(self.A[moving] / m)), float(np.min(g_brake)))
        a_t = g * e
        step = np.abs(a_t - self.a)
        need = step > self.Jdt
        sigma = float(np.min(self.Jdt[need] / step[need])) if np.any(need) else 1.0
        a = self.a + sigma * (a_t - self.a)
        # velocity guard, per axis: keep every axis able to ramp its acceleration to zero (at full jerk) before
        # |v| reaches V; only binds when the shared sigma has left an axis's ramp-down behind
        J, v0 = self.J, self.v
        room_up = np.maximum(self.V_hard - v0, 0.0)
        room_dn = np.maximum(self.V_hard + v0, 0.0)
        a_hi = 2.0 * room_up / (np.sqrt(dt * dt + 2.0 * room_up / J) + dt)
        a_lo = -2.0 * room_dn / (np.sqrt(dt * dt + 2.0 * room_dn / J) + dt)
        lo = np.maximum(a_lo, self.a - self.Jdt)
        hi = np.minimum(a_hi, self.a + self.Jdt)
        a = np.minimum(np.maximum(a, lo), hi)  # if the interval were empty (never, from a reachable state): jerk wins
        v = self.v + a * dt
        self.limited = bool(np.any(v != v_desired)) if np.all(np.isfinite(v_desired)) else True
        self.a, self.v = a, v
        return v


class TorqueLimiter:
    """Joint torques into |tau| <= tau_max and |tau - tau_last| <= tau_rate_max dt: no command steps the torque
    beyond the drive's rate (the torque counterpart of ``JointLimiter``'s acceleration limit)."""

    fast = K.AVAILABLE  # the same step compiled (core.kernels.torque_limit_into; tests/test_fast_path.py)

    def __init__(self, tau_max, tau_rate_max, dt: float):
        self.tau_max = np.asarray(tau_max, dtype=float)
        self.step_max = np.asarray(tau_rate_max, dtype=float) * dt
        self._lo, self._step_lo = -self.tau_max, -self.step_max
        self.last: np.ndarray | None = None
        self.limited = False

    def reset(self, tau0=None) -> None:
        """A new stream; ``tau0``: the torque the drive applies now (its brake's), else the first command sets it."""
        self.last = None if tau0 is None else np.clip(np.asarray(tau0, dtype=float), -self.tau_max, self.tau_max)
        self.limited = False

    def __call__(self, tau) -> np.ndarray:
        """The torque to send for the wanted ``tau``: rate-limited from the last one sent, then clipped."""
        want = np.asarray(tau, dtype=float)
        if self.fast and want.shape == self.tau_max.shape:  # the same lines below, compiled
            out = np.empty_like(self.tau_max)
            has_last = self.last is not None
            self.limited = K.torque_limit_into(np.ascontiguousarray(want), self.last if has_last else out, has_last,
                                               self.tau_max, self.step_max, out)
            self.last = out
            return out
        finite = np.isfinite(want)
        bad = not finite.all()
        if bad:  # never sent: a non-finite entry keeps the torque sent last on that joint
            want = np.where(finite, want, 0.0 if self.last is None else self.last)
        if want.shape != self.tau_max.shape:
            raise ValueError(f"tau: expected {self.tau_max.shape[0]} values, got shape {want.shape}")
        if self.last is None:
            out = want.clip(self._lo, self.tau_max)
        else:  # last + clip(want - last), in place (a new array: what earlier ticks returned keeps its values)
            out = want - self.last
            out.clip(self._step_lo, self.step_max, out=out)
            out += self.last
            out.clip(self._lo, self.tau_max, out=out)
        self.limited = bad or not (out == want).all()
        self.last = out
        return out


class StreamCheck:
    """Velocity, acceleration and jerk of a joint-velocity command stream against limits (what a controller checks).

    ``feed`` takes each command's joint velocity with the number of cycles since the previous one and says what
    it broke (None: nothing); ``peak`` keeps the largest |value| / limit seen of each.

    ``spacing="interval"`` (a velocity stream): a command after a gap of n cycles changes velocity and
    acceleration over n cycles. ``spacing="samples"`` (a position stream, J519): the velocity is the secant
    over the gap, each derivative is taken between the midpoints of the previous one's intervals, so a
    position sample missing from a smooth stream leaves its derivatives as they were.
    """

    def __init__(self, limits: JointLimits, dt: float, tolerance: float = 1e-6, spacing: str = "interval"):
        if spacing not in ("interval", "samples"):
            raise ValueError(f"spacing: expected 'interval' or 'samples', got {spacing!r}")
        self.samples = spacing == "samples"
        self.V = np.asarray(limits.velocity, dtype=float) * (1.0 + tolerance)
        self.A = np.asarray(limits.acceleration, dtype=float) * (1.0 + tolerance)
        self.J = np.asarray(limits.jerk, dtype=float) * (1.0 + tolerance)
        self.dt = dt
        self._lims = np.stack((self.V, self.A, self.J))
        self.peaks = np.zeros(3)  # the largest |value| / limit seen of velocity, acceleration, jerk (``peak``: by name)
        self.reset()

    @property
    def peak(self) -> dict[str, float]:
        """The largest |value| / limit seen of each, by name."""
        return dict(zip(self._NAMES, (float(p) for p in self.peaks)))

    def reset(self) -> None:
        """A new stream, at rest."""
        self.v = np.zeros_like(self.V)
        self.a = np.zeros_like(self.V)
        self._t, self._m, self._n = 0.0, -0.5 * self.dt, -self.dt  # at rest: the last sample, v's and a's midpoints

    fast = K.AVAILABLE  # the same check compiled (core.kernels.stream_check_feed; tests/test_fast_path.py)
    _NAMES = ("velocity", "acceleration", "jerk")

    def feed(self, v, cycles: int = 1) -> str | None:
        v = np.asarray(v, dtype=float)
        h = max(1, int(cycles)) * self.dt
        h_a = h_j = h
        if self.samples:  # derivatives between midpoints: uniform spacing gives h_a = h_j = dt, as above
            t = self._t + h
            m = t - 0.5 * h
            n = 0.5 * (m + self._m)
            h_a, h_j = m - self._m, n - self._n
            self._t, self._m, self._n = t, m, n
        if self.fast and v.shape == self.V.shape:
            a = np.empty_like(self.V)
            k, i, x = K.stream_check_feed(v, self.v, self.a, self.V, self.A, self.J, h_a, h_j, a, self.peaks)
            self.v, self.a = v.copy(), a
            if k < 0:
                return None
            return f"J{i + 1} {self._NAMES[k]} {abs(float(x)):.4g} over its limit {float(self._lims[k, i]):.4g}"
        # 3 x n: velocity, acceleration, jerk over their limits; a corrupted command (~1e306, NaN), or one after it,
        # breaks the limits (a NaN ratio counts as infinite), no more
        with np.errstate(over="ignore", invalid="ignore"):
            a = (v - self.v) / h_a
            j = (a - self.a) / h_j
            r = np.nan_to_num(np.abs(np.stack((v, a, j))) / self._lims, nan=np.inf, posinf=np.inf)
        self.v, self.a = v, a
        worst = None
        rows = r.max(axis=1)
        for k, name in enumerate(self._NAMES):
            if rows[k] > self.peaks[k]:
                self.peaks[k] = rows[k]
            if rows[k] > 1.0 and worst is None:
                i = int(np.argmax(r[k]))
                x = (v, a, j)[k][i]
                worst = f"J{i + 1} {name} {abs(float(x)):.4g} over its limit {float(self._lims[k, i]):.4g}"
        return worst
