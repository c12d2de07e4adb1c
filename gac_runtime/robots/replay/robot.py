"""``ReplayRobot``: feeds recorded states, one per command, and keeps what the runtime sent.

The recording is a mapping of arrays (an ``.npz`` as tests/data/replay holds): ``seq``, ``bits``, ``q``, ``qdot`` and
``wrench`` per state. Each command moves the replay on by one state; there is no clock, no socket and no physics,
so a run over it measures the runtime's own tick (``benchmarks/tick_full.py``).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from gac_runtime.core.limits import JointLimits, TorqueLimiter
from gac_runtime.model.state import RobotState
from gac_runtime.robots.base import Robot
from gac_runtime.transport.protocol import ErrorCode, Status, StatusBits, robot_state

FIELDS = ("seq", "bits", "q", "qdot", "wrench")


class ReplayRobot(Robot):
    def __init__(self, qdot_max, rec: Mapping[str, np.ndarray], *, keep: bool = True, repeat: int = 1,
                 limits: JointLimits | None = None, dt: float | None = None, rehearsals: int = 0, cut_every: int = 0,
                 torque: tuple | None = None):
        """``keep``: store every command sent (``sent``); ``repeat``: play the recording this many times over;
        ``limits``, ``dt``: shape the commands with a link's joint limiter (as a real link does; else scale only);
        ``rehearsals``: run the loop's rehearsal (when it set one) this many times before each state, as a link
        waiting for its status does; ``cut_every``: ``status_waiting`` says True at every cut_every-th ask (0: never),
        so that rehearsals are cut short after varying sections, as a status coming in during one cuts it;
        ``torque``: (tau_max, tau_rate_max, dt): the link takes joint torques through that limiter (a torque law's
        replay; ``sent`` then holds the torques)."""
        super().__init__(qdot_max, limits, dt)
        if torque is not None:
            self.actuations = ("torque",)
            self.torque_limiter = TorqueLimiter(*torque)
            self.mode = "torque"
        self.rehearsals_per_state = rehearsals
        self.cut_every, self.waiting_asks = cut_every, 0
        missing = [f for f in FIELDS if f not in rec]
        if missing:
            raise ValueError(f"replay recording: missing arrays {missing}; expected {list(FIELDS)}")
        n = len(rec["q"])
        self._states = [robot_state(Status(int(rec["seq"][i]) + k * n, 0, StatusBits(int(rec["bits"][i])), ErrorCode.NONE, 0, 0,
                                           tuple(rec["q"][i]), tuple(rec["qdot"][i]), tuple(rec["wrench"][i])), 0)
                        for k in range(repeat) for i in range(n)]
        self.keep, self.i, self.sent, self._on = keep, 0, [], False

    @property
    def is_connected(self) -> bool:
        return self._on

    def connect(self, timeout_s: float = 2.0) -> RobotState:
        self._on = True
        return self._states[0]

    def _read_state(self, timeout_s: float = 0.0, due_ns: int | None = None, spin_s: float = 0.0003) -> RobotState | None:
        for _ in range(self.rehearsals_per_state):
            if not self._rehearsing():  # none set, or it failed and the loop took it away
                break
            self._run_rehearsal(0)
        return self._states[self.i] if self.i < len(self._states) else None

    def status_waiting(self) -> bool:
        self.waiting_asks += 1
        return self.cut_every > 0 and self.waiting_asks % self.cut_every == 0

    def _send(self, seq: int, qdot: np.ndarray, last: bool) -> None:
        if not last:
            if self.keep:
                self.sent.append((seq, np.array(qdot)))
            self.i += 1

    def _send_torque(self, seq: int, tau: np.ndarray, last: bool) -> None:
        self._send(seq, tau, last)

    def _finish(self) -> None:
        self._send(0, np.zeros(len(self.qdot_max)), True)

    def disconnect(self) -> None:
        self._on = False
