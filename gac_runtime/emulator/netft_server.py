"""The emulated F/T sensor as an ATI Net F/T box: RDT requests in, one record per controller cycle out.

START (0x0002, realtime) streams to the sender until STOP or its sample count runs out; SET_SOFTWARE_BIAS
(0x0042) zeroes the box at the current reading, as the real box does. Readings are the sensor's raw load (tool
weight, bias and noise included), in counts of ``counts_per_force`` / ``counts_per_torque``.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gac_runtime.common.config import ConfigValueError
from gac_runtime.common.log import get_logger
from gac_runtime.transport import netft as N
from gac_runtime.transport.udp import drain, open_udp

log = get_logger(__name__)


@dataclass(frozen=True)
class NetFtServerConfig:
    host: str = "127.0.0.1"
    port: int = N.PORT
    counts_per_force: float = N.COUNTS_DEFAULT
    counts_per_torque: float = N.COUNTS_DEFAULT

    def __post_init__(self):
        if not 0 <= self.port <= 65535:
            raise ConfigValueError("port", f"must be a port number 0..65535, got {self.port}")
        if not (self.counts_per_force > 0 and self.counts_per_torque > 0):
            raise ConfigValueError("counts_per_force", "counts must be > 0")


class NetFtServer:
    def __init__(self, cfg: NetFtServerConfig, reading: Callable[[], np.ndarray]):
        self.cfg = cfg
        self.reading = reading
        self.sock = open_udp(cfg.host, cfg.port)
        self.address = self.sock.getsockname()
        self._buf = bytearray(64)
        self.clients: dict[tuple, int] = {}  # address -> samples left (-1: endless)
        self.bias = np.zeros(6)
        self.rdt_seq = 0
        self.ft_seq = 0
        self.status = 0
        self.rx = Counter()
        log.info("netft_listening", host=self.address[0], port=self.address[1])

    def poll(self) -> None:
        """Handle pending requests."""
        for data, addr in drain(self.sock, self._buf, self.rx):
            req = N.try_decode_request(data)
            if isinstance(req, N.ProtocolError):
                self.rx["bad_request"] += 1
                continue
            self.rx[req.command.name.lower()] += 1
            if req.command in (N.Command.START_REALTIME, N.Command.START_BUFFERED):
                self.clients[addr] = -1 if req.sample_count == 0 else req.sample_count
                self._send(addr, self._counts())  # the current sample at once (a lockstep arm may not cycle yet)
            elif req.command is N.Command.STOP:
                self.clients.pop(addr, None)
            elif req.command is N.Command.SET_SOFTWARE_BIAS:
                self.bias = np.asarray(self.reading(), dtype=float).copy()

    def publish(self) -> None:
        """One record to every streaming client (call once per sample: here, per controller cycle)."""
        self.ft_seq += 1
        if not self.clients:
            return
        counts = self._counts()
        for addr, left in list(self.clients.items()):
            self._send(addr, counts)
            if left > 0:
                if left == 1:
                    del self.clients[addr]
                else:
                    self.clients[addr] = left - 1

    def _counts(self) -> tuple[int, ...]:
        return N.to_counts(np.asarray(self.reading(), dtype=float) - self.bias, self.cfg.counts_per_force,
                           self.cfg.counts_per_torque)

    def _send(self, addr, counts) -> None:
        self.rdt_seq += 1
        try:
            self.sock.sendto(N.encode_record(N.Record(self.rdt_seq, self.ft_seq, self.status, counts)), addr)
        except OSError as e:
            self.rx[f"send_error_{e.errno}"] += 1

    def close(self) -> None:
        self.sock.close()
