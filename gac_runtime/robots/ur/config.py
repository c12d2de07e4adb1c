from __future__ import annotations

from dataclasses import dataclass

from gac_runtime.common.config import ConfigValueError


@dataclass(frozen=True)
class UrConfig:
    """The link to a UR's controller (ur_rtde connects to the fixed ports 29999, 30003 and 30004 of robot_host)."""

    robot_host: str = "127.0.0.1"
    connect_timeout_s: float = 5.0  # the controller answering and the control script running
    # the script's RTDE watchdog (setWatchdog): the program stops when no command comes for 1 / watchdog_hz s
    watchdog_hz: float = 50.0
    payload_kg: float | None = None  # setPayload at connect (the tool beyond the flange); None: the installation's
    payload_cog_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # its centre of mass in the flange frame
    dry_run: bool = False  # connect, read the states, run the law, upload no script: nothing is sent

    def __post_init__(self):
        if not self.connect_timeout_s > 0:
            raise ConfigValueError("connect_timeout_s", "must be > 0")
        if not 1.0 <= self.watchdog_hz <= 500.0:
            raise ConfigValueError("watchdog_hz", f"must be in [1, 500] Hz (the controller cycles at 500), got "
                                                  f"{self.watchdog_hz}")
        if self.payload_kg is not None and not 0.0 <= self.payload_kg <= 5.0:
            raise ConfigValueError("payload_kg", f"must be in [0, 5] kg (a UR5e carries 5), got {self.payload_kg}")
        if len(self.payload_cog_m) != 3:
            raise ConfigValueError("payload_cog_m", f"expected 3 values, got {list(self.payload_cog_m)}")
