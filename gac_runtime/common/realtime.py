"""Real-time options for a cell PC: SCHED_FIFO at a priority, CPU affinity, locked memory (``loop.realtime``).

Each is asked of the OS where it is permitted; a refusal is one logged line naming what was refused, why, and
what permits it (the run goes on without it unless ``require`` is set). docs/realtime.md says what a PREEMPT_RT
kernel and an isolated core change.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from dataclasses import dataclass

from gac_runtime.common.config import ConfigValueError
from gac_runtime.common.errors import PreflightError
from gac_runtime.common.log import get_logger

log = get_logger(__name__)

_MCL_CURRENT, _MCL_FUTURE = 1, 2


@dataclass(frozen=True)
class RealtimeConfig:
    priority: int | None = None  # SCHED_FIFO priority 1..99; null: the normal scheduler
    cpus: tuple[int, ...] | None = None  # pin the process to these CPUs (e.g. an isolated core); null: any
    lock_memory: bool = False  # mlockall(MCL_CURRENT | MCL_FUTURE): no page faults in the loop
    require: bool = False  # a refusal stops the run before any motion (else: one warning line, and on without it)

    def __post_init__(self):
        if self.priority is not None and not 1 <= self.priority <= 99:
            raise ConfigValueError("priority", f"SCHED_FIFO priorities are 1..99, got {self.priority}")
        if self.cpus is not None:
            n = os.cpu_count() or 1
            if not self.cpus or any(c < 0 or c >= n for c in self.cpus):
                raise ConfigValueError("cpus", f"expected CPU numbers in 0..{n - 1}, got {list(self.cpus)}")

    @property
    def asked(self) -> bool:
        return self.priority is not None or self.cpus is not None or self.lock_memory


_HOW = {
    "priority": "run as root, or give the user an rtprio limit (/etc/security/limits.conf: @realtime - rtprio 99) "
                "or CAP_SYS_NICE",
    "cpus": "the CPUs must be in this process's cpuset (see `taskset -p $$`, the container's --cpuset-cpus)",
    "lock_memory": "raise the memlock limit (ulimit -l unlimited; limits.conf: @realtime - memlock unlimited) or CAP_IPC_LOCK",
}


def apply_realtime(cfg: RealtimeConfig) -> dict:
    """Ask the OS for what ``cfg`` asks; returns what was applied and what was refused (one line each)."""
    applied, refused = {}, {}
    if cfg.cpus is not None:
        try:
            os.sched_setaffinity(0, set(cfg.cpus))
            applied["cpus"] = sorted(os.sched_getaffinity(0))
        except OSError as e:
            refused["cpus"] = f"CPU affinity {list(cfg.cpus)} refused ({e.strerror}): {_HOW['cpus']}"
    if cfg.lock_memory:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0:
            applied["lock_memory"] = True
        else:
            refused["lock_memory"] = f"locking memory refused ({os.strerror(ctypes.get_errno())}): {_HOW['lock_memory']}"
    if cfg.priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(cfg.priority))
            applied["priority"] = os.sched_getparam(0).sched_priority
        except OSError as e:
            refused["priority"] = f"SCHED_FIFO priority {cfg.priority} refused ({e.strerror}): {_HOW['priority']}"
    for what, line in refused.items():
        log.warning("realtime_refused", what=what, detail=line)
    if applied:
        log.info("realtime_applied", **applied)
    if refused and cfg.require:
        raise PreflightError("; ".join(refused.values()))
    return {"applied": applied, "refused": refused}


def reset_realtime() -> None:
    """Back to the normal scheduler (a test, or a process that leaves its loop); what cannot be undone stays."""
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError:
        pass
