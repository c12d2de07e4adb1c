"""The loop's rehearsal schedule, handed to the link that waits for the status (loop.rehearse_s, rehearse_repeat).

A link waiting for a status whose due time it knows breaks its wait ``lead_s`` before that time and runs the loop's
rehearsal (the tick's own code on copies of its state, changing nothing): once, or with ``repeat`` again and again
until the status is in. The schedule decides when; the link only asks it. Its clock is injected (tests drive it).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass
class RehearsalSchedule:
    """When a waiting read rehearses. ``run``: the loop's rehearsal; ``count``: how many ran."""

    run: Callable[[], None]
    lead_s: float  # rehearse this long before the status is due
    repeat: bool = False  # again after each one until the status comes
    clock: Callable[[], int] = field(default=time.perf_counter_ns)  # ns, the clock due times are on
    count: int = 0
    active: bool = True  # False once the loop has switched it off (a rehearsal failed): the episode goes on without

    def first_at(self, due_ns: int | None) -> int | None:
        """When a wait for a status due at ``due_ns`` breaks for its first rehearsal; None: no due time, switched off,
        or too late (the status may come any moment)."""
        if due_ns is None or not self.active:
            return None
        at = due_ns - int(self.lead_s * 1e9)
        return at if at > self.clock() else None

    def rehearse(self, now: int) -> int | None:
        """One rehearsal, at ``now``; when the next is due (``repeat``: at once), or None (once only, or switched off)."""
        self.run()
        self.count += 1
        return now if self.repeat and self.active else None

    def stop(self) -> None:
        """No more rehearsals (one failed: the run goes on without them)."""
        self.active = False
