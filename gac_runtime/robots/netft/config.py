from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from gac_runtime.common.config import ConfigValueError
from gac_runtime.transport.netft import COUNTS_DEFAULT, PORT


@dataclass(frozen=True)
class FtLinkConfig:
    """Where the wrench comes from: the robot link's own status, or a Net F/T box over RDT.

    robot: the wrench the gac protocol's STATUS carries; status: the force block of a Stream Motion v4 status;
    rdt: an ATI Net F/T box at host:port.
    """

    source: Literal["robot", "status", "rdt"] = "robot"
    host: str = "127.0.0.1"
    port: int = PORT
    counts_per_force: float = COUNTS_DEFAULT  # the box's configuration page says its values
    counts_per_torque: float = COUNTS_DEFAULT
    timeout_s: float = 0.05  # no new sample for this long -> a fault, a safe stop
    connect_timeout_s: float = 2.0
    bias_on_connect: bool = False  # send SET_SOFTWARE_BIAS when streaming starts (the runtime zeroes at rest anyway)

    def __post_init__(self):
        if not 1 <= self.port <= 65535:
            raise ConfigValueError("port", f"must be a port number 1..65535, got {self.port}")
        if not (self.counts_per_force > 0 and self.counts_per_torque > 0):
            raise ConfigValueError("counts_per_force", "counts per unit must be > 0")
        if not (self.timeout_s > 0 and self.connect_timeout_s > 0):
            raise ConfigValueError("timeout_s", "timeouts must be > 0")
