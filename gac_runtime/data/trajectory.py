"""``Trajectory``: a run's ticks kept in memory as arrays (the recorder's row layout), for notebooks and scripts.

``Runtime(cfg, robot, keep_trajectory=True).run()`` fills one; ``runtime.trajectory`` then maps every field of
``recorder.record_dtype(dof)`` (t, e_G, e_C, kp, kr, kd, action, q, qdot, qdot_cmd, wrench, g, ...) to an array with one
row per control tick. The rows are preallocated for the episode's longest run: nothing allocates in the loop.
"""

from __future__ import annotations

import numpy as np

from gac_runtime.data.recorder import record_dtype


class Trajectory:
    def __init__(self, capacity: int, dof: int = 6):
        self._rows = np.zeros(max(1, int(capacity)), dtype=record_dtype(dof))
        self.n = 0

    def row(self) -> np.void:
        """The next row to fill (the same interface as ``EpisodeRecorder.row``); past the capacity, the last one again."""
        return self._rows[min(self.n, len(self._rows) - 1)]

    def commit(self) -> None:
        self.n = min(self.n + 1, len(self._rows))

    def arrays(self) -> dict[str, np.ndarray]:
        """Field name -> array of the ticks so far (copies)."""
        rows = self._rows[: self.n]
        return {name: rows[name].copy() for name in rows.dtype.names if name != "crc"}

    def __len__(self) -> int:
        return self.n
