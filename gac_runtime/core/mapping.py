"""Action-to-gain mapping h(a) of § Action Mapping to Gains, its inverse, and the damping rule.

k_p1,2 = 10^(a_1,2 + 2.5), k_p3 = 10^(1.5 a_3 + 2.0), k_r1..3 = 10^(0.6 a_4..6 + 2.0),
K_d = 8 * diag(k_p, k_r)^0.5. Gains are diagonal: K_p, K_R are returned as 3-vectors.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gac_runtime.common.errors import ConfigValueError


def _six(values, name: str) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    if a.shape != (6,):
        raise ValueError(f"{name}: expected 6 values, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains non-finite values {a.tolist()}")
    return a


@dataclass(frozen=True)
class ActionMapping:
    """log10(k_i) = scale_i * a_i + offset_i for a in [-1, 1]^6, order (kp1, kp2, kp3, kr1, kr2, kr3)."""

    scale: tuple[float, ...] = (1.0, 1.0, 1.5, 0.6, 0.6, 0.6)
    offset: tuple[float, ...] = (2.5, 2.5, 2.0, 2.0, 2.0, 2.0)
    damping_factor: float = 8.0  # K_d = damping_factor * sqrt(K)
    _scale: np.ndarray = field(init=False, repr=False, compare=False)
    _offset: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        try:
            s, o = _six(self.scale, "scale"), _six(self.offset, "offset")
        except ValueError as e:
            raise ConfigValueError("", str(e)) from None
        if np.any(s <= 0.0):
            raise ConfigValueError("scale", f"every entry must be > 0, got {s.tolist()}")
        if not (np.isfinite(self.damping_factor) and self.damping_factor > 0.0):
            raise ConfigValueError("damping_factor", f"must be > 0, got {self.damping_factor}")
        object.__setattr__(self, "scale", tuple(float(v) for v in s))  # normalized: lists from JSON compare equal
        object.__setattr__(self, "offset", tuple(float(v) for v in o))
        object.__setattr__(self, "damping_factor", float(self.damping_factor))
        object.__setattr__(self, "_scale", s)
        object.__setattr__(self, "_offset", o)

    def gains(self, a) -> np.ndarray:
        """h(a): the stiffness diagonal [kp1, kp2, kp3, kr1, kr2, kr3] for an action a (not clipped)."""
        return 10.0 ** (self._scale * _six(a, "action") + self._offset)

    def action(self, k, *, clip: bool = False) -> np.ndarray:
        """h^-1(k): the action that maps to the stiffness diagonal k; clip=True clips to [-1, 1]."""
        k = _six(k, "gains")
        if np.any(k <= 0.0):
            raise ValueError(f"gains: must be > 0, got {k.tolist()}")
        a = (np.log10(k) - self._offset) / self._scale
        return np.clip(a, -1.0, 1.0) if clip else a

    def damping(self, k) -> np.ndarray:
        """K_d diagonal = damping_factor * sqrt(k)."""
        return self.damping_factor * np.sqrt(k)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The stiffness range that a in [-1, 1]^6 reaches."""
        return 10.0 ** (self._offset - self._scale), 10.0 ** (self._offset + self._scale)

    def to_dict(self) -> dict:
        return {"scale": list(self.scale), "offset": list(self.offset), "damping_factor": self.damping_factor}


PAPER_MAPPING = ActionMapping()
