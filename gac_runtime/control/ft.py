"""F/T processing: bias zeroing, tool-gravity compensation, optional low-pass, wrench moved to the tool frame.

The raw reading is the load of the tool side on the sensor, in the sensor frame: tool weight + contact
wrench + bias (+ noise). The admittance law wants T_e, the external wrench on the tool, in tool axes at
the tool point:  w_s = raw - bias - weight(R_ws);  T_e = Ad_{g_st}^T w_s  with g_st the tool in the sensor frame.
The tool's mass, centre of mass and the sensor's pose come from the robot description; the config may override them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gac_runtime.common.config import ConfigValueError
from gac_runtime.control.schema import PoseConfig, Vec3
from gac_runtime.core import geometry as G
from gac_runtime.core import kernels as K
from gac_runtime.core.statics import GRAVITY_WORLD, weight_load
from gac_runtime.model.description import RobotDescription


@dataclass(frozen=True)
class FtGuardConfig:
    """When a reading is not a load on the tool: the sensor changed under the runtime (a foreign 'set software bias', a
    drifting or re-zeroed box). Either is a safe stop (ft_fault).

    zeroed: the reading fell, in one sample and by at least ``zeroed_step_n``, to zero on all six axes (within
    ``zeroed_force_n`` / ``zeroed_torque_nm``) where the runtime's own model of the unloaded reading (its bias and the
    tool's weight) says it reads at least ``zeroed_step_n``: what a box's bias does, and no contact can do.
    pushed: the measured wrench did more work on the tool (the sum of wrench . twist step while |F| >= ``min_force_n``,
    never below 0) than ``max_work_j`` + F_peak^2 / (2 ``contact_stiffness_n_m``) + the tool's peak kinetic energy
    (its inertia on the sensor reads as a load while it slows): a passive contact gives back at most the energy it
    stored, F^2 / 2k for the contact chain's stiffness k (sensor, mount, tool, surface: the emulated one's about 2e5
    N/m, from a tight hole's 0.036 J at 120 N); a phantom load pushes the tool through free space for as long as it
    lasts, F^2 / K of the law's spring K at least (up to 3.2e3 N/m).
    """

    enabled: bool = True
    zeroed_force_n: float = 0.25  # per axis; the emulated sensor's noise is 0.05 N (1 sigma)
    zeroed_torque_nm: float = 0.02
    zeroed_step_n: float = 1.0
    min_force_n: float = 1.0
    max_work_j: float = 0.02  # a 6.2 N phantom (the tool's weight) trips it after 3.2 mm of travel
    contact_stiffness_n_m: float = 2e4  # the softest contact chain the allowance assumes

    def __post_init__(self):
        for name in ("zeroed_force_n", "zeroed_torque_nm", "zeroed_step_n", "min_force_n", "max_work_j", "contact_stiffness_n_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ConfigValueError(name, f"must be a finite number > 0, got {v!r}")


@dataclass(frozen=True)
class FtConfig:
    """F/T processing. Tool mass, COM and sensor pose: null = the robot description's (e.g. after calibration, set them)."""

    tool_mass_kg: float | None = None  # mass on the sensor's measuring side (holder + peg)
    tool_com_m: Vec3 | None = None  # its centre of mass in the sensor frame
    sensor_in_flange: PoseConfig | None = None  # sensor frame in the flange frame
    bias_duration_s: float = 0.5  # average this long at rest before control starts; 0 = no zeroing
    lowpass_tau_s: float = 0.0  # first-order low-pass time constant; 0 = off
    gravity: Vec3 = GRAVITY_WORLD  # world frame, m/s^2
    guard: FtGuardConfig = field(default_factory=FtGuardConfig)  # a sensor that changed under the runtime: a stop

    def __post_init__(self):
        if self.tool_mass_kg is not None and not self.tool_mass_kg >= 0:
            raise ConfigValueError("tool_mass_kg", "must be >= 0")
        if not 0 <= self.bias_duration_s <= 10.0:
            raise ConfigValueError("bias_duration_s", f"must be in [0, 10] s (the arm holds still meanwhile), got "
                                                      f"{self.bias_duration_s}")
        if not 0 <= self.lowpass_tau_s <= 1.0:
            raise ConfigValueError("lowpass_tau_s", f"must be in [0, 1] s, got {self.lowpass_tau_s}")
        if not np.all(np.isfinite(self.gravity)):
            raise ConfigValueError("gravity", "must be finite")


class FtProcessor:
    """Turns raw readings into T_e (tool frame). Call ``add_bias_sample`` at rest, then ``finish_bias``."""

    def __init__(self, cfg: FtConfig, robot: RobotDescription, flange_T_tool: np.ndarray, dt: float, fast: bool = False):
        self.cfg = cfg
        self.fast = fast and K.AVAILABLE  # ``contact`` in one compiled pass (same numbers)
        flange_T_sensor = np.array(robot.flange_T_ft) if cfg.sensor_in_flange is None else cfg.sensor_in_flange.matrix()
        mass = robot.tool_mass if cfg.tool_mass_kg is None else cfg.tool_mass_kg
        com = robot.tool_com_ft if cfg.tool_com_m is None else cfg.tool_com_m
        self.sensor_T_tool = G.se3_inverse(flange_T_sensor) @ flange_T_tool
        self._R_ts = self.sensor_T_tool[:3, :3].T  # tool-to-sensor rotation, transposed: R_ws = R_wt R_ts
        self._AdT = np.ascontiguousarray(G.adjoint(self.sensor_T_tool).T)  # moves a wrench from the sensor frame to the tool frame
        self.tool_mass = float(mass)
        self._mg = mass * np.asarray(cfg.gravity, dtype=float)
        self._com = np.asarray(com, dtype=float)
        # weight_load(R_wt R_ts) = W R_wt^T m g with W = [R_ts^T; hat(com) R_ts^T]: T_e's weight term is AdT W R_wt^T m g
        self._AdT_W = self._AdT @ np.vstack((self._R_ts.T, G.hat(self._com) @ self._R_ts.T))
        self._AdT_W = np.ascontiguousarray(self._AdT_W)
        self.dt = dt
        self.alpha = 1.0 if cfg.lowpass_tau_s == 0.0 else dt / (cfg.lowpass_tau_s + dt)
        self._raw = np.zeros(6)  # the reading as the kernel takes it, whatever array the link decoded into
        self.guard = FtGuard(cfg.guard, self)
        self.reset()  # (the guard's too)

    def reset(self) -> None:
        """Forget the bias and the filter state (a new episode zeroes the sensor again)."""
        self.bias = np.zeros(6)
        self._bias_sum = np.zeros(6)
        self._bias_n = 0
        self._filtered = np.zeros(6)  # after zeroing the contact wrench is zero: start the filter there (tool axes)
        self._AdT_bias = np.zeros(6)
        self.guard.reset()

    def weight_load(self, R_wt: np.ndarray) -> np.ndarray:
        """The tool weight's load on the sensor in the sensor frame, for tool orientation R_wt."""
        return weight_load(R_wt @ self._R_ts, self._mg, self._com)

    def add_bias_sample(self, raw: np.ndarray, R_wt: np.ndarray) -> str | None:
        """One reading at rest towards the bias; None, or why the sensor changed under the runtime (``FtGuard``)."""
        why = self.guard.zeroed(raw, R_wt)
        self._bias_sum += raw - self.weight_load(R_wt)
        self._bias_n += 1
        return why

    def bias_estimate(self) -> np.ndarray:
        """The bias as known now: the mean of the samples so far (``finish_bias``: the same mean), else the last one."""
        return self._bias_sum / self._bias_n if self._bias_n else self.bias

    def unloaded_force(self, R_wt: np.ndarray) -> float:
        """|force| the sensor reads with nothing touching the tool at orientation R_wt (the bias so far and the weight)."""
        return float(np.linalg.norm(self.bias_estimate()[:3] + self.weight_load(R_wt)[:3]))

    def finish_bias(self) -> np.ndarray:
        if self._bias_n:
            self.bias = self._bias_sum / self._bias_n
            self._AdT_bias = np.ascontiguousarray(self._AdT @ self.bias)
        return self.bias

    def contact_sensor(self, raw: np.ndarray, R_wt: np.ndarray) -> np.ndarray:
        """External wrench on the tool at the sensor origin, sensor frame (compensated, not filtered)."""
        return raw - self.bias - self.weight_load(R_wt)

    def process(self, raw: np.ndarray, R_wt: np.ndarray) -> np.ndarray:
        """T_e: external wrench on the tool, tool axes at the tool point (compensated, filtered).

        T_e = Ad^T (raw - bias - weight(R_wt)), with Ad^T bias and Ad^T W precomputed (``contact_sensor`` is the
        same in the sensor frame); the filter is linear, so filtering in tool axes is filtering in sensor axes.
        """
        T = self._AdT @ raw - self._AdT_bias - self._AdT_W @ (R_wt.T @ self._mg)
        if self.alpha < 1.0:
            self._filtered = self._filtered + self.alpha * (T - self._filtered)
            return self._filtered
        return T

    def contact(self, raw: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, float]:
        """(T_e, |T_e force|) at tool pose g: ``process`` and the force's magnitude, N (the fast path: one kernel)."""
        if not self.fast:
            T = self.process(raw, g[:3, :3])
            return T, float(np.linalg.norm(T[:3]))
        self._raw[:] = raw
        T = np.empty(6)
        force = K.contact_wrench_into(self._AdT, self._raw, self._AdT_bias, self._AdT_W, g, self._mg, T)
        if self.alpha < 1.0:
            self._filtered = T = self._filtered + self.alpha * (T - self._filtered)
            force = float(np.linalg.norm(T[:3]))
        return T, force


class FtGuard:
    """``FtGuardConfig``'s two checks on each control tick's reading (the F/T section); a message when one trips."""

    def __init__(self, cfg: FtGuardConfig, ft: FtProcessor):
        self.cfg, self.ft = cfg, ft
        self.fast = ft.fast  # core.kernels.ft_guard_step: the same checks in one compiled pass
        self._half_m_dt2 = 0.5 * ft.tool_mass / ft.dt ** 2  # the tool's kinetic energy from a pose step
        self._args = (cfg.zeroed_force_n, cfg.zeroed_torque_nm, cfg.zeroed_step_n, cfg.min_force_n, cfg.max_work_j,
                      cfg.contact_stiffness_n_m, self._half_m_dt2)
        self.reset()

    def reset(self) -> None:
        self._prev = np.zeros(6)  # the last reading, sensor frame
        self._p = np.zeros(12)  # the tool pose then: p, then R row by row (world)
        self._st = np.zeros(6)  # [a reading seen, a pose seen, the work so far, the last fall to zero, peak |F|^2,
        #                          the tool's peak kinetic energy]

    @property
    def work(self) -> float:
        """J: the measured force's work on the tool since it last fell below ``min_force_n``."""
        return float(self._st[2])

    @property
    def allowance(self) -> float:
        """J: the most work a passive contact could give back now (max_work_j + F_peak^2 / 2k + the tool's peak kinetic
        energy)."""
        return self.cfg.max_work_j + 0.5 * float(self._st[4]) / self.cfg.contact_stiffness_n_m + float(self._st[5])

    def _zeroed_message(self, step: float, R_wt: np.ndarray) -> str | None:
        unloaded = self.ft.unloaded_force(R_wt)
        if step >= self.cfg.zeroed_step_n and unloaded >= self.cfg.zeroed_step_n:
            return (f"the F/T reading fell to zero in one sample (by {step:.3g} N) where the unloaded tool reads "
                    f"{unloaded:.3g} N: the sensor was zeroed under the runtime (a 'set software bias' from another host?)")
        return None

    def zeroed(self, raw: np.ndarray, R_wt: np.ndarray) -> str | None:
        """None, or the message when the reading fell to zero in one sample where the unloaded tool reads more."""
        c = self.cfg
        if not c.enabled:
            return None
        prev, seen = self._prev, self._st[0] > 0
        self._prev, self._st[0] = np.array(raw, dtype=float), 1.0
        a = np.abs(self._prev)
        if not seen or a[:3].max() > c.zeroed_force_n or a[3:].max() > c.zeroed_torque_nm:
            return None
        return self._zeroed_message(float(np.linalg.norm(prev[:3] - self._prev[:3])), R_wt)

    def _pushed_message(self, F_norm: float) -> str:
        return (f"the measured load ({F_norm:.3g} N) did {self.work:.3g} J of work on the tool (a passive contact gives "
                f"back {self.allowance:.3g} J at most): the sensor reads a load that is not there (re-zeroed or drifting)")

    def check(self, raw: np.ndarray, T_e: np.ndarray, g: np.ndarray) -> str | None:
        """None, or why this reading is not a load on the tool (T_e: this tick's compensated wrench, tool axes)."""
        c = self.cfg
        if not c.enabled:
            return None
        if self.fast:
            code = K.ft_guard_step(raw, T_e, g, self._prev, self._p, self._st, *self._args)
            if code & 1:
                why = self._zeroed_message(float(self._st[3]), g[:3, :3])
                if why is not None:
                    return why
            return self._pushed_message(float(np.linalg.norm(T_e[:3]))) if code & 2 else None
        why = self.zeroed(raw, g[:3, :3])  # both checks run on every reading, as the kernel runs them
        pushed = False
        f2 = float(T_e[:3] @ T_e[:3])
        if f2 < c.min_force_n * c.min_force_n:
            self._st[2] = self._st[4] = self._st[5] = 0.0
        elif self._st[1] > 0:
            self._st[4] = max(self._st[4], f2)
            dp = g[:3, 3] - self._p[:3]
            self._st[5] = max(self._st[5], self._half_m_dt2 * float(dp @ dp))
            # the wrench's work over the step, in tool axes at the tool point: f . R^T dp + tau . dtheta
            R0, R = self._p[3:].reshape(3, 3), g[:3, :3]
            dtheta = 0.5 * G.vee(R0.T @ R - R.T @ R0)
            dW = float(T_e[:3] @ (R.T @ dp) + T_e[3:] @ dtheta)
            self._st[2] = max(0.0, self._st[2] + dW)
            pushed = self._st[2] > self.allowance
        self._p, self._st[1] = np.r_[g[:3, 3], g[:3, :3].ravel()], 1.0
        if why is not None:
            return why
        return self._pushed_message(float(np.sqrt(f2))) if pushed else None
