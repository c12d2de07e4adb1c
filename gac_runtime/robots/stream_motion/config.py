from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from gac_runtime.common.config import ConfigValueError


@dataclass(frozen=True)
class StreamMotionConfig:
    """The Stream Motion link to a FANUC controller (J519)."""

    robot_host: str = "127.0.0.1"
    robot_port: int = 60015
    connect_timeout_s: float = 5.0  # for each reply during the pre-flight, and for the ready bit after START
    version: int = 3  # what the client asks with; it then adopts the controller's available_version
    payload: Literal["full", "none"] = "full"  # which column of the threshold tables is in force
    start_move: int | None = None  # set the controller's start_move (0-9) before starting; null: leave it
    dry_run: bool = False  # do_motn_ctrl = 0: the law runs, nothing moves; the summary says what would have been sent

    def __post_init__(self):
        if not 1 <= self.robot_port <= 65535:
            raise ConfigValueError("robot_port", f"must be a port number 1..65535, got {self.robot_port}")
        if not self.connect_timeout_s > 0:
            raise ConfigValueError("connect_timeout_s", "must be > 0")
        if self.version not in (3, 4, 5):
            raise ConfigValueError("version", f"expected 3, 4 or 5, got {self.version}")
        if self.start_move is not None and not 0 <= self.start_move <= 9:
            raise ConfigValueError("start_move", f"must be 0..9, got {self.start_move}")
