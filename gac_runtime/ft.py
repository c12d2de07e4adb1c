"""F/T processing: bias zeroing, tool-gravity compensation, optional low-pass, wrench moved to the tool frame.

The raw reading is the load of the tool side on the sensor, in the sensor frame: tool weight + contact
wrench + bias (+ noise). The admittance law wants T_e, the external wrench on the tool, in tool axes at
the tool point:  w_s = raw - bias - weight(R_ws);  T_e = Ad_{g_st}^T w_s  with g_st the tool in the sensor frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gac_runtime import geometry as G
from gac_runtime.config import ConfigValueError
from gac_runtime.schema import PoseConfig, Vec3, _positive

GRAVITY = 9.81


@dataclass(frozen=True)
class FtConfig:
    tool_mass_kg: float  # mass on the sensor's measuring side (holder + peg)
    tool_com_m: Vec3  # its centre of mass in the sensor frame
    sensor_in_flange: PoseConfig  # sensor frame in the flange frame
    bias_duration_s: float = 0.5  # average this long at rest before control starts; 0 = no zeroing
    lowpass_tau_s: float = 0.0  # first-order low-pass time constant; 0 = off
    gravity: Vec3 = (0.0, 0.0, -GRAVITY)  # world frame, m/s^2

    def __post_init__(self):
        if self.tool_mass_kg < 0:
            raise ConfigValueError("tool_mass_kg", "must be >= 0")
        if self.bias_duration_s < 0:
            raise ConfigValueError("bias_duration_s", "must be >= 0")
        if self.lowpass_tau_s < 0:
            raise ConfigValueError("lowpass_tau_s", "must be >= 0")


class FtProcessor:
    """Turns raw readings into T_e (tool frame). Call ``add_bias_sample`` at rest, then ``finish_bias``."""

    def __init__(self, cfg: FtConfig, flange_T_tool: np.ndarray, dt: float):
        self.cfg = cfg
        flange_T_sensor = cfg.sensor_in_flange.matrix()
        self.sensor_T_tool = G.se3_inverse(flange_T_sensor) @ flange_T_tool
        self._R_ts = self.sensor_T_tool[:3, :3].T  # tool-to-sensor rotation, transposed: R_ws = R_wt R_ts
        self._AdT = G.adjoint(self.sensor_T_tool).T  # moves a wrench from the sensor frame to the tool frame
        self._mg = cfg.tool_mass_kg * np.asarray(cfg.gravity, dtype=float)
        self._com = np.asarray(cfg.tool_com_m, dtype=float)
        self.alpha = 1.0 if cfg.lowpass_tau_s == 0.0 else dt / (cfg.lowpass_tau_s + dt)
        self.bias = np.zeros(6)
        self._bias_sum = np.zeros(6)
        self._bias_n = 0
        self._filtered = np.zeros(6)  # after zeroing the contact wrench is zero: start the filter there

    def weight_load(self, R_wt: np.ndarray) -> np.ndarray:
        """The tool weight's load on the sensor in the sensor frame, for tool orientation R_wt."""
        R_ws = R_wt @ self._R_ts
        f = R_ws.T @ self._mg
        return np.concatenate((f, np.cross(self._com, f)))

    def add_bias_sample(self, raw: np.ndarray, R_wt: np.ndarray) -> None:
        self._bias_sum += raw - self.weight_load(R_wt)
        self._bias_n += 1

    def finish_bias(self) -> np.ndarray:
        if self._bias_n:
            self.bias = self._bias_sum / self._bias_n
        return self.bias

    def contact_sensor(self, raw: np.ndarray, R_wt: np.ndarray) -> np.ndarray:
        """External wrench on the tool at the sensor origin, sensor frame (compensated, not filtered)."""
        return raw - self.bias - self.weight_load(R_wt)

    def process(self, raw: np.ndarray, R_wt: np.ndarray) -> np.ndarray:
        """T_e: external wrench on the tool, tool axes at the tool point (compensated, filtered)."""
        w = self.contact_sensor(raw, R_wt)
        if self.alpha < 1.0:
            self._filtered = self._filtered + self.alpha * (w - self._filtered)
            w = self._filtered
        return self._AdT @ w
