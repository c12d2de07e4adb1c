"""The runtime's own safety step: contact-force and workspace stops, and the tool-speed limit.

``Safety.check`` runs after the law, before anything is sent: it returns a stop reason (the tick sends zero
velocity and the episode ends) or the scale that brings the tool-point speed inside its limit (the law
rescales its command and its state with it, ``AdmittanceLaw.rescale``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gac_runtime.common.config import ConfigValueError
from gac_runtime.common.config import positive as _positive
from gac_runtime.control import ceilings
from gac_runtime.control.schema import Vec3
from gac_runtime.control.stop import StopReason
from gac_runtime.core import kernels as K


@dataclass(frozen=True)
class WorkspaceConfig:
    """Axis-aligned box (world frame, m) the tool point must stay in."""

    min: Vec3 = (0.15, -0.5, 0.02)
    max: Vec3 = (0.90, 0.5, 0.90)

    def __post_init__(self):
        if not (np.all(np.isfinite(self.min)) and np.all(np.isfinite(self.max))):
            raise ConfigValueError("min", "must be finite")
        if any(lo >= hi for lo, hi in zip(self.min, self.max)):
            raise ConfigValueError("min", f"each min must be below its max, got min={self.min} max={self.max}")
        ceilings.check("min", self.min, "workspace")
        ceilings.check("max", self.max, "workspace")


@dataclass(frozen=True)
class SafetyConfig:
    workspace: WorkspaceConfig = field(default_factory=WorkspaceConfig)
    max_force_n: float = 150.0  # contact force (compensated F/T) above this -> stop, fault
    max_tool_speed_m_s: float = 0.03  # the twist state is scaled down to this tool-point speed
    # torque laws (gic, cic): the measured tool-point speed above this stops the episode (a runaway guard; the
    # impedance laws have no twist state to scale)
    max_tool_speed_torque_m_s: float = 1.0

    def __post_init__(self):
        _positive("max_force_n", self.max_force_n)
        _positive("max_tool_speed_m_s", self.max_tool_speed_m_s)
        _positive("max_tool_speed_torque_m_s", self.max_tool_speed_torque_m_s)
        # the force's ceiling depends on the link (a simulated study may drop the stop): runtime.config.RunConfig checks it
        ceilings.check("max_tool_speed_m_s", self.max_tool_speed_m_s, "tool_speed")
        ceilings.check("max_tool_speed_torque_m_s", self.max_tool_speed_torque_m_s, "tool_speed_torque")


class Safety:
    """Checks one tick's command against the configured limits."""

    def __init__(self, cfg: SafetyConfig, fast: bool = False):
        self.cfg = cfg
        self._ws_min = np.array(cfg.workspace.min)
        self._ws_max = np.array(cfg.workspace.max)
        self.message = ""
        self.fast = fast and K.AVAILABLE  # the box and the speed in one compiled pass (same numbers)

    def check(self, force: float, p: np.ndarray, J_b: np.ndarray, qdot: np.ndarray, torque: bool = False) -> StopReason | float:
        """A stop reason (``message`` says why), or the scale s <= 1 to apply to the command.

        ``torque``: qdot is the measured joint velocity under a torque law; beyond ``max_tool_speed_torque_m_s`` a stop."""
        cfg = self.cfg
        if force > cfg.max_force_n:
            return self.stop_for(0, force, p, 0.0)[0]
        if self.fast:
            v_tool = K.tool_speed_or_outside(p, self._ws_min, self._ws_max, J_b, qdot)
            outside = v_tool < 0.0
        else:
            outside = bool(np.any(p < self._ws_min) or np.any(p > self._ws_max))
        if outside:
            return self.stop_for(1, force, p, 0.0)[0]
        if not self.fast:
            v_tool = float(np.linalg.norm(J_b[:3] @ qdot))  # |J_s[:3] qdot| = |R J_b[:3] qdot|: no second Jacobian
        if torque:
            if v_tool > cfg.max_tool_speed_torque_m_s:
                return self.stop_for(2, force, p, v_tool)[0]
            return 1.0
        if v_tool > cfg.max_tool_speed_m_s:
            return cfg.max_tool_speed_m_s / v_tool
        return 1.0

    def stop_for(self, which: int, force: float, p: np.ndarray, v_tool: float) -> tuple[StopReason, str]:
        """The stop ``check`` returns, by index (0: force, 1: workspace, 2: tool speed under a torque law), and its
        ``message`` (set and returned): one wording for this step and the compiled tick's (control.compiled)."""
        if which == 0:
            self.message = f"contact force {force:.1f} N over the limit {self.cfg.max_force_n:g} N"
            return StopReason.FORCE_LIMIT, self.message
        if which == 1:
            self.message = f"tool point {np.round(p, 3).tolist()} m left the workspace box"
            return StopReason.WORKSPACE, self.message
        self.message = f"tool point moving at {v_tool:.2f} m/s, over the limit {self.cfg.max_tool_speed_torque_m_s:g} m/s"
        return StopReason.SPEED_LIMIT, self.message
