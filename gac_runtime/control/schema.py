"""The configuration schemas: what the YAML files under configs/ may say, with units and checks.

Each dataclass is one YAML section. Types are enforced by ``gac_runtime.config``; the ``__post_init__``
checks refuse values of the right type that make no sense (negative periods, unstable inertia, ...).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from gac_runtime.common.config import ConfigValueError
from gac_runtime.common.config import positive as _positive
from gac_runtime.control import ceilings
from gac_runtime.core import geometry as G
from gac_runtime.core.laws import discrete_spectral_radius
from gac_runtime.core.limits import DlsParams
from gac_runtime.core.redundancy import NullSpaceParams
from gac_runtime.core.mapping import PAPER_MAPPING, ActionMapping

Vec3 = tuple[float, float, float]
Vec6 = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class PoseConfig:
    """A rigid transform: position in m, orientation as roll/pitch/yaw in degrees (R = Rz Ry Rx)."""

    position: Vec3 = (0.0, 0.0, 0.0)
    rpy_deg: Vec3 = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if not np.all(np.isfinite(self.position)):
            raise ConfigValueError("position", "must be finite")
        if not np.all(np.isfinite(self.rpy_deg)) or np.any(np.abs(self.rpy_deg) > 360.0):
            raise ConfigValueError("rpy_deg", f"each angle must be a finite number of degrees within +-360, got "
                                              f"{list(self.rpy_deg)}")
        if np.any(np.abs(self.position) > 100.0):
            raise ConfigValueError("position", f"must be within 100 m of its frame, got {list(self.position)}")

    def matrix(self) -> np.ndarray:
        r, p, y = np.deg2rad(self.rpy_deg)
        return G.make_pose(G.rotation_rpy(r, p, y), self.position)


@dataclass(frozen=True)
class RobotConfig:
    """Which arm, and where its tool (control) frame is."""

    model: str
    tool: PoseConfig | None = None  # tool frame in the flange frame; null = the model's default peg tip

    def __post_init__(self):
        from gac_runtime.model.registry import ROBOTS

        if self.model not in ROBOTS:
            raise ConfigValueError("model", f"unknown robot model {self.model!r}; known: {', '.join(sorted(ROBOTS))}")


@dataclass(frozen=True)
class MappingConfig:
    """The action-to-gain mapping h(a): log10 k_i = scale_i a_i + offset_i, K_d = damping_factor sqrt(K)."""

    scale: Vec6 = PAPER_MAPPING.scale  # the paper's numbers have one home: gac_runtime.core.mapping
    offset: Vec6 = PAPER_MAPPING.offset
    damping_factor: float = PAPER_MAPPING.damping_factor

    def mapping(self) -> ActionMapping:
        return ActionMapping(self.scale, self.offset, self.damping_factor)

    def __post_init__(self):
        _positive("scale", self.scale)
        _positive("damping_factor", self.damping_factor)


@dataclass(frozen=True)
class DlsConfig:
    sigma_threshold: float = 0.02  # damping starts below this smallest singular value of J
    lambda_max: float = 0.05  # damping at a singularity

    def __post_init__(self):
        _positive("sigma_threshold", self.sigma_threshold)
        _positive("lambda_max", self.lambda_max)

    def params(self) -> DlsParams:
        return DlsParams(self.sigma_threshold, self.lambda_max)


@dataclass(frozen=True)
class NullSpaceConfig:
    """A redundant arm's posture (more than 6 joints; core.redundancy): held in the null space of the tool's task."""

    velocity_gain_1_s: float = 1.0  # admittance laws: posture velocity per rad of posture error
    stiffness_nm_rad: float = 10.0  # torque laws: posture stiffness
    damping_nms_rad: float | None = None  # torque laws; null: 2 sqrt(stiffness)

    def __post_init__(self):
        for name in ("velocity_gain_1_s", "stiffness_nm_rad", "damping_nms_rad"):
            v = getattr(self, name)
            if v is not None and not v >= 0.0:
                raise ConfigValueError(name, f"must be >= 0, got {v}")

    def params(self) -> NullSpaceParams:
        return NullSpaceParams(self.velocity_gain_1_s, self.stiffness_nm_rad, self.damping_nms_rad)


@dataclass(frozen=True)
class ControllerConfig:
    """The law and its fixed parameters."""

    # gac: geometric admittance, body frame; cac: Cartesian admittance, world axes (velocity-servoed arms);
    # gic / cic: their torque (impedance) counterparts, the paper's simulation laws (torque-driven arms)
    law: Literal["gac", "cac", "gic", "cic"]
    period_s: float  # control period dt, s
    inertia: Vec6  # desired inertia M diagonal: kg x3, kg m^2 x3
    joint_speed_scale: float  # fraction of the data-sheet joint speeds the command may use, (0, 1]
    mapping: MappingConfig = field(default_factory=MappingConfig)
    dls: DlsConfig = field(default_factory=DlsConfig)
    null_space: NullSpaceConfig = field(default_factory=NullSpaceConfig)  # only an arm with more than 6 joints has one
    fast_path: bool = True  # the compiled kernels (same numbers to 1e-12); false: the readable reference path
    # the tool pose and J_b compiled too (core.kernels.chain_pose_jacobian, with fast_path): pinocchio's bits; false:
    # pinocchio computes them
    fast_kinematics: bool = True
    # the tick as one compiled call (control.compiled, with fast_path and fast_kinematics): the same commands to
    # 1e-12; false: the fast path's kernels called section by section
    compiled_tick: bool = True

    def __post_init__(self):
        _positive("period_s", self.period_s)
        ceilings.check("period_s", self.period_s, "period")
        _positive("inertia", self.inertia)
        if not 0.0 < self.joint_speed_scale <= 1.0:
            raise ConfigValueError("joint_speed_scale", f"must be in (0, 1], got {self.joint_speed_scale}")
        if self.law in ("gic", "cic"):
            return  # no admittance integrator: the arm's own inertia integrates the torque
        # The explicit update must be stable over every gain the mapping can reach.
        mapping = self.mapping.mapping()
        _, k_hi = mapping.bounds()
        d_hi = mapping.damping(k_hi)
        for i, (m, k, d) in enumerate(zip(self.inertia, k_hi, d_hi)):
            rho = discrete_spectral_radius(m, k, d, self.period_s)
            if rho >= 1.0:
                axis = "xyz"[i % 3] + (" (translation)" if i < 3 else " (rotation)")
                raise ConfigValueError(
                    "inertia",
                    f"the discrete law is unstable on axis {axis} at the top of the gain range "
                    f"(k={k:.4g}, K_d={d:.4g}, dt={self.period_s}): spectral radius {rho:.3f} >= 1; "
                    f"raise inertia[{i}] above about {self.period_s * d:.3g} or shorten period_s",
                )


@dataclass(frozen=True)
class FixedGainsConfig:
    """Fixed stiffness, as an action a in [-1, 1]^6 through h(a), or as explicit diagonals."""

    action: Vec6 | None = None
    kp: Vec3 | None = None  # N/m
    kr: Vec3 | None = None  # N m/rad

    def __post_init__(self):
        explicit = self.kp is not None or self.kr is not None
        if self.action is None and not explicit:
            raise ConfigValueError("", "give either action, or both kp and kr")
        if self.action is not None and explicit:
            raise ConfigValueError("", "give either action, or kp and kr, not both")
        if self.action is not None and not all(-1.0 <= a <= 1.0 for a in self.action):
            raise ConfigValueError("action", f"every entry must be in [-1, 1], got {list(self.action)}")
        if explicit:
            if self.kp is None or self.kr is None:
                raise ConfigValueError("kp" if self.kp is None else "kr", "missing key (kp and kr go together)")
            _positive("kp", self.kp)
            _positive("kr", self.kr)

    def stiffness(self, mapping: ActionMapping) -> np.ndarray:
        if self.action is not None:
            return mapping.gains(self.action)
        return np.array(self.kp + self.kr, dtype=float)
