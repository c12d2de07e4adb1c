"""Joint-command limits: damped least-squares inversion and uniform speed scaling (direction kept).

One home for both: the laws use them on q̇_d = J⁻¹ V, every robot link uses ``scale_to_limits`` on what it sends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
    return Vt.T @ (inv * (U.T @ V)), s_min, lam2 > 0.0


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
