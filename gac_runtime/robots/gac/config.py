from __future__ import annotations

from dataclasses import dataclass

from gac_runtime.common.config import positive
from gac_runtime.common.errors import ConfigValueError


@dataclass(frozen=True)
class GacRobotConfig:
    robot_host: str = "127.0.0.1"
    robot_port: int = 60015  # J519's controller port
    local_host: str = "127.0.0.1"
    local_port: int = 0  # 0: any free port
    connect_timeout_s: float = 2.0
    start_retry_s: float = 0.2  # resend START this often until the first status arrives
    # waiting for a status that has no due time (a lockstep robot): poll this long before sleeping in select(); the
    # wake-up of a sleeping process is slow (docs/benchmarks.md). Worth it when this process has a core of its own. 0: off
    spin_s: float = 0.0
    # a rehearsal (loop.rehearse_s) also sends its scratch command, from this link's socket, to a socket of the link's
    # own on local_host (never to the robot), and reads it back: the kernel's send and receive paths are then warm
    # when the real command goes (a sendto after an idle spell is slower than a hot one). false: pack only
    rehearse_sendto: bool = True
    max_seq_jump: int = 1000  # a status this many sequence numbers ahead of the last is not believed (8 s at 8 ms)
    # a torque-driven arm (its statuses say TORQUE_DRIVEN): what every torque command is limited to; null: the
    # robot description's (model.description.TorqueDrive)
    tau_max: tuple[float, ...] | None = None  # N m, one a joint
    tau_rate_max: tuple[float, ...] | None = None  # N m/s

    def __post_init__(self):
        for name in ("robot_port", "local_port"):
            v = getattr(self, name)
            if not 0 <= v <= 65535:
                raise ConfigValueError(name, f"must be a port number 0..65535, got {v}")
        if self.robot_port == 0:
            raise ConfigValueError("robot_port", "must not be 0")
        if not 0.0 <= self.spin_s <= 1.0:
            raise ConfigValueError("spin_s", f"must be 0..1 s, got {self.spin_s}")
        if not self.connect_timeout_s > 0:
            raise ConfigValueError("connect_timeout_s", "must be > 0")
        for name in ("tau_max", "tau_rate_max"):
            if getattr(self, name) is not None:
                positive(name, getattr(self, name))
