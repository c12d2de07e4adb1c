"""F/T processing: bias zeroing, tool-gravity compensation, optional low-pass, wrench moved to the tool frame.

The raw reading is the load of the tool side on the sensor, in the sensor frame: tool weight + contact
wrench + bias (+ noise). The admittance law wants T_e, the external wrench on the tool, in tool axes at
the tool point:  w_s = raw - bias - weight(R_ws);  T_e = Ad_{g_st}^T w_s  with g_st the tool in the sensor frame.
The tool's mass, centre of mass and the sensor's pose come from the robot description; the config may override them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gac_runtime.common.config import ConfigValueError
from gac_runtime.common.objects import shallow_copy
from gac_runtime.control.schema import PoseConfig, Vec3
from gac_runtime.core import geometry as G
from gac_runtime.core import kernels as K
from gac_runtime.core.statics import GRAVITY_WORLD, weight_load
from gac_runtime.model.description import RobotDescription


@dataclass(frozen=True)
class FtConfig:
    """F/T processing. Tool mass, COM and sensor pose: null = the robot description's (e.g. after calibration, set them)."""

    tool_mass_kg: float | None = None  # mass on the sensor's measuring side (holder + peg)
    tool_com_m: Vec3 | None = None  # its centre of mass in the sensor frame
    sensor_in_flange: PoseConfig | None = None  # sensor frame in the flange frame
    bias_duration_s: float = 0.5  # average this long at rest before control starts; 0 = no zeroing
    lowpass_tau_s: float = 0.0  # first-order low-pass time constant; 0 = off
    gravity: Vec3 = GRAVITY_WORLD  # world frame, m/s^2

    def __post_init__(self):
        if self.tool_mass_kg is not None and not self.tool_mass_kg >= 0:
            raise ConfigValueError("tool_mass_kg", "must be >= 0")
        if not self.bias_duration_s >= 0:
            raise ConfigValueError("bias_duration_s", "must be >= 0")
        if not self.lowpass_tau_s >= 0:
            raise ConfigValueError("lowpass_tau_s", "must be >= 0")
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
        self._mg = mass * np.asarray(cfg.gravity, dtype=float)
        self._com = np.asarray(com, dtype=float)
        # weight_load(R_wt R_ts) = W R_wt^T m g with W = [R_ts^T; hat(com) R_ts^T]: T_e's weight term is AdT W R_wt^T m g
        self._AdT_W = self._AdT @ np.vstack((self._R_ts.T, G.hat(self._com) @ self._R_ts.T))
        self._AdT_W = np.ascontiguousarray(self._AdT_W)
        self.alpha = 1.0 if cfg.lowpass_tau_s == 0.0 else dt / (cfg.lowpass_tau_s + dt)
        self._raw = np.zeros(6)  # the reading as the kernel takes it, whatever array the link decoded into
        self.reset()

    def reset(self) -> None:
        """Forget the bias and the filter state (a new episode zeroes the sensor again)."""
        self.bias = np.zeros(6)
        self._bias_sum = np.zeros(6)
        self._bias_n = 0
        self._filtered = np.zeros(6)  # after zeroing the contact wrench is zero: start the filter there (tool axes)
        self._AdT_bias = np.zeros(6)

    def weight_load(self, R_wt: np.ndarray) -> np.ndarray:
        """The tool weight's load on the sensor in the sensor frame, for tool orientation R_wt."""
        return weight_load(R_wt @ self._R_ts, self._mg, self._com)

    def add_bias_sample(self, raw: np.ndarray, R_wt: np.ndarray) -> None:
        self._bias_sum += raw - self.weight_load(R_wt)
        self._bias_n += 1

    def finish_bias(self) -> np.ndarray:
        if self._bias_n:
            self.bias = self._bias_sum / self._bias_n
            self._AdT_bias = np.ascontiguousarray(self._AdT @ self.bias)
        return self.bias

    def contact_sensor(self, raw: np.ndarray, R_wt: np.ndarray) -> np.ndarray:
        """External wrench on the tool at the sensor origin, sensor frame (compensated, not filtered)."""
        return raw - self.bias - self.weight_load(R_wt)

    def process(self, raw: np.ndarray, R_wt: np.ndarray, commit: bool = True) -> np.ndarray:
        """T_e: external wrench on the tool, tool axes at the tool point (compensated, filtered).

        T_e = Ad^T (raw - bias - weight(R_wt)), with Ad^T bias and Ad^T W precomputed (``contact_sensor`` is the
        same in the sensor frame); the filter is linear, so filtering in tool axes is filtering in sensor axes.
        ``commit=False``: the filter state stays (a rehearsal).
        """
        T = self._AdT @ raw - self._AdT_bias - self._AdT_W @ (R_wt.T @ self._mg)
        if self.alpha < 1.0 and commit:
            self._filtered = self._filtered + self.alpha * (T - self._filtered)
            return self._filtered
        return T

    def shadow(self) -> FtProcessor:
        """A copy whose ``contact`` leaves this processor as it is (a rehearsal's): the filter state is replaced, never
        written into, and the kernel's input buffer is its own."""
        s = shallow_copy(self)
        s._raw = np.zeros(6)
        return s

    def contact(self, raw: np.ndarray, g: np.ndarray, commit: bool = True) -> tuple[np.ndarray, float]:
        """(T_e, |T_e force|) at tool pose g: ``process`` and the force's magnitude, N (the fast path: one kernel)."""
        if not self.fast:
            T = self.process(raw, g[:3, :3], commit)
            return T, float(np.linalg.norm(T[:3]))
        self._raw[:] = raw
        T = np.empty(6)
        force = K.contact_wrench_into(self._AdT, self._raw, self._AdT_bias, self._AdT_W, g, self._mg, T)
        if self.alpha < 1.0 and commit:
            self._filtered = T = self._filtered + self.alpha * (T - self._filtered)
            force = float(np.linalg.norm(T[:3]))
        return T, force
