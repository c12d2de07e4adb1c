"""What a run reports: progress lines while it runs, the summary (``gac run --summary-json``) when it ends."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gac_runtime.control.stop import StopReason


@dataclass
class Progress:
    t: float
    phase: str
    depth_m: float
    lateral_m: float
    force_n: float
    e_G: np.ndarray


@dataclass
class RunSummary:
    success: bool
    stop_reason: StopReason
    message: str
    task: str
    law: str
    ticks: int
    duration_s: float
    time_to_success_s: float | None
    deadline_misses: int
    stale_ticks: int
    tick_compute_us: dict[str, float]
    wake_late_us: dict[str, float]
    tick_cpu_us: dict[str, float]  # the tick's thread CPU time (thread_time_ns), beside its wall time (0: the in-process arm)
    peak_force_n: float
    final_depth_m: float
    final_lateral_m: float
    final_e_G: list[float]
    phase: str
    robot_cmd_missed: int
    robot_cmd_stale: int
    link: dict[str, int] = field(default_factory=dict)
    gain_channel: dict[str, int] = field(default_factory=dict)  # what the gain channel accepted and refused, by reason
    stall: str | None = None  # a time limit or a standstill explained: a singular wrist or elbow, a joint at its limit, ...
    sections_us: dict[str, dict[str, float]] = field(default_factory=dict)  # per section of the tick: p50/p99/max
    recording_error: str | None = None  # a write error stopped the recording (the run went on)
    realtime: dict = field(default_factory=dict)  # loop.realtime: what the OS applied and refused
    # status arrival at this host's socket (kernel timestamp) -> command sent, p50/p99/max: the tick plus the wait
    # before it (a wake-up, a rehearsal running on); {} where the link cannot tell (emulated in-process, replay)
    reply_us: dict[str, float] = field(default_factory=dict)

    @property
    def is_fault(self) -> bool:
        return StopReason(self.stop_reason).is_fault

    def to_dict(self) -> dict:
        d = dict(self.__dict__)
        d["stop_reason"] = str(self.stop_reason)
        return d
