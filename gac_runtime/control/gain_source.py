"""Gain sources: where the stiffness of each tick comes from, behind one ``GainSource`` protocol.

The base source of the arbiter is one of: a ``PhaseSchedule`` (fixed gains per named phase, from config),
the scripted expert in-process, or a learned policy (``gac_runtime.learning.policy.PolicySchedule``).
A ``PhaseSchedule`` walks through named phases (e.g. approach -> insert); each phase has fixed gains and
an ``until`` condition on e_G (and time) that moves the schedule on to the next phase, never back.
A source may also offer ``rehearse(s, t)``: ``stiffness``'s work with no change of state, which the loop's rehearsal
runs before each status (loop.rehearse_s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from gac_runtime.common.config import ConfigValueError
from gac_runtime.core.mapping import ActionMapping
from gac_runtime.control.schema import FixedGainsConfig


Input = Literal["gcev", "cev"]


@runtime_checkable
class GainSource(Protocol):
    """What the runtime asks of a base gain source each tick."""

    input: Input  # the error vector it reads: e_G ("gcev") or e_C ("cev")
    index: int  # its phase index (recorded per tick)

    @property
    def phase(self) -> str:
        """Its phase name (progress lines)."""

    @property
    def name(self) -> str:
        """What it is, for the recording's ``gain_source``."""

    def reset(self) -> None:
        """A new episode starts."""

    def stiffness(self, s: np.ndarray, t: float) -> np.ndarray:
        """The 6 stiffness diagonals for this tick, from the error vector s and the control time t."""


@dataclass(frozen=True)
class PhaseCondition:
    """All conditions given must hold. e_G = [e_p; e_R], |e_R| = 2 sin(angle)."""

    lateral_below_m: float | None = None  # |e_G[0:2]|: distance off the insertion axis, tool frame
    rotation_below: float | None = None  # |e_G[3:6]|
    axial_above_m: float | None = None  # e_G[2] (negative while the tool is short of the goal)
    after_s: float | None = None  # time since the control loop started

    def __post_init__(self):
        if all(v is None for v in (self.lateral_below_m, self.rotation_below, self.axial_above_m, self.after_s)):
            raise ConfigValueError("", "give at least one condition")

    def holds(self, e_G: np.ndarray, t: float) -> bool:
        if self.lateral_below_m is not None and math.hypot(e_G[0], e_G[1]) >= self.lateral_below_m:
            return False
        if self.rotation_below is not None and math.hypot(e_G[3], e_G[4], e_G[5]) >= self.rotation_below:
            return False
        if self.axial_above_m is not None and e_G[2] <= self.axial_above_m:
            return False
        if self.after_s is not None and t < self.after_s:
            return False
        return True


@dataclass(frozen=True)
class PhaseConfig:
    name: str
    gains: FixedGainsConfig
    until: PhaseCondition | None = None  # leave for the next phase when it holds; null on the last phase


class PhaseSchedule:
    """Fixed gains per phase; ``stiffness(e_G, t)`` returns the 6 stiffness diagonals for this tick."""

    input = "gcev"
    name = "PhaseSchedule"

    def __init__(self, phases: tuple[PhaseConfig, ...], mapping: ActionMapping):
        if not phases:
            raise ConfigValueError("schedule", "needs at least one phase")
        self.phases = phases
        self._k = [p.gains.stiffness(mapping) for p in phases]
        self.index = 0

    def reset(self) -> None:
        self.index = 0

    @property
    def phase(self) -> str:
        return self.phases[self.index].name

    def stiffness(self, e_G: np.ndarray, t: float) -> np.ndarray:
        while self.index + 1 < len(self.phases):
            until = self.phases[self.index].until
            if until is None or not until.holds(e_G, t):
                break
            self.index += 1
        return self._k[self.index]
