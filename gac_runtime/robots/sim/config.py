from __future__ import annotations

from dataclasses import dataclass, field

from gac_runtime.emulator.config import EmulatorConfig


@dataclass(frozen=True)
class SimRobotConfig:
    """In-process robot: the emulated controller, stepped once per command (lockstep)."""

    emulator: EmulatorConfig = field(default_factory=EmulatorConfig)
    seed: int = 0  # seeds the start pose of each session and the F/T noise
