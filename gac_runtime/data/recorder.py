"""The demonstration recorder: one append-only file per episode, fixed-size records, never loses data.

File layout (little-endian, numpy's native order on every platform this runs on):

    header   b"GACREC01" | u32 header_size | JSON (schema + episode metadata), space-padded to header_size
    records  N x record_dtype(dof).itemsize bytes; each record ends in a CRC32 of its other bytes
    trailer  (closed episodes only) b"GACEND01" | JSON outcome | u32 crc32(JSON) | u32 json_size | b"GACEND01"
             (format 3; formats 1 and 2 have no crc32: b"GACEND01" | JSON | u32 json_size | b"GACEND01")

The loop fills rows of a preallocated block; every ``flush_s`` (<= 0.1 s) or when the block is full the
bytes go to a writer thread that appends, flushes and fsyncs them. After a kill -9 everything up to the
last fsync reads back; a torn last record is detected (size or CRC) and dropped, and the missing trailer
marks the episode incomplete rather than corrupt.
"""

from __future__ import annotations

import json
import os
import queue
import threading
import time
import zlib
from pathlib import Path

import numpy as np

from gac_runtime.common.log import get_logger

log = get_logger(__name__)

MAGIC = b"GACREC01"
END = b"GACEND01"
# 2: action_cmd (the gain source's commanded action) after action; 3: the trailer's JSON under a CRC32 (a flipped byte
# in the outcome is damage, not a different outcome); 4: the joint fields (q, qdot, qdot_cmd) hold the header's
# ``schema.dof`` values (formats 1-3: always 6; a 6-joint format-4 record is a format-3 one). Readers read 1-3 as well.
FORMAT_VERSION = 4
FORMAT_VERSIONS = (1, 2, 3, 4)
JOINT_FIELDS = ("q", "qdot", "qdot_cmd")
HEADER_ALIGN = 4096

_FIELDS_V1 = [

        ("t", "<f8"),  # s since the control loop started
        ("tick", "<u4"),
        ("robot_seq", "<u4"),
        ("status", "<u4"),  # robot status bits
        ("source", "u1"),  # gain source index: gain_protocol.SOURCES
        ("phase", "u1"),  # schedule phase index
        ("flags", "<u2"),  # bit 0: joint-speed scaling active
        ("e_G", "<f8", (6,)),
        ("e_C", "<f8", (6,)),
        ("kp", "<f8", (3,)),  # applied stiffness, N/m
        ("kr", "<f8", (3,)),  # N m/rad
        ("kd", "<f8", (6,)),  # applied damping
        ("action", "<f8", (6,)),  # h^-1(kp, kr) of the applied (clamped, slewed) gains, not clipped
        ("q", "<f8", (6,)),
        ("qdot", "<f8", (6,)),
        ("qdot_cmd", "<f8", (6,)),
        ("wrench_raw", "<f8", (6,)),  # raw F/T reading, sensor frame
        ("wrench", "<f8", (6,)),  # T_e: compensated external wrench, tool frame
        ("g", "<f8", (4, 4)),
        ("g_d", "<f8", (4, 4)),
        ("crc", "<u4"),
]
_I_ACTION = [f[0] for f in _FIELDS_V1].index("action") + 1
# v2: the commanded action, h^-1 of what the gain source asked this tick (the policy's output, the expert's packet with
# its noise, the phase's gains) before the bounds and the slew
RECORD_DTYPES = {1: np.dtype(_FIELDS_V1, align=False),
                 2: np.dtype(_FIELDS_V1[:_I_ACTION] + [("action_cmd", "<f8", (6,))] + _FIELDS_V1[_I_ACTION:], align=False)}
RECORD_DTYPES[3] = RECORD_DTYPES[2]  # format 3 changed the trailer only
RECORD_DTYPES[4] = RECORD_DTYPES[3]  # format 4: the same for 6 joints (record_dtype for others)
RECORD_DTYPE = RECORD_DTYPES[FORMAT_VERSION]  # a 6-joint arm's records
RECORD_SIZE = RECORD_DTYPE.itemsize


def record_dtype(dof: int = 6, fmt: int = FORMAT_VERSION) -> np.dtype:
    """The record layout of format ``fmt`` for an arm of ``dof`` joints (formats before 4: 6 joints only)."""
    base = RECORD_DTYPES[fmt]
    if dof == 6:
        return base
    if fmt < 4:
        raise ValueError(f"recording format {fmt} has 6 joints, not {dof}")
    return np.dtype([(n, base[n].base.str, (dof,)) if n in JOINT_FIELDS else (n, base[n].str) if base[n].shape == ()
                     else (n, base[n].base.str, base[n].shape) for n in base.names], align=False)


def pack_trailer(outcome: dict, fmt: int = FORMAT_VERSION) -> bytes:
    """The outcome trailer in format ``fmt``."""
    body = json.dumps(outcome, default=str).encode()
    crc = zlib.crc32(body).to_bytes(4, "little") if fmt >= 3 else b""
    return END + body + crc + len(body).to_bytes(4, "little") + END


def parse_trailer(data: bytes, records_start: int, fmt: int) -> tuple[dict | None, int, bool]:
    """(outcome, where the trailer starts, damaged) of a file's bytes: (None, len, False) when there is no trailer (the
    recording was cut off); damaged when its marker is there but it does not read (its CRC, its JSON, its size)."""
    end = len(data)
    crc_size = 4 if fmt >= 3 else 0
    if end - records_start >= 20 + crc_size and data[end - 8:] == END:
        jlen = int.from_bytes(data[end - 12:end - 8], "little")
        start = end - 12 - crc_size - jlen - 8
        if start >= records_start and data[start:start + 8] == END:
            body = data[start + 8:start + 8 + jlen]
            crc_ok = not crc_size or zlib.crc32(body) == int.from_bytes(data[end - 16:end - 12], "little")
            try:
                outcome = json.loads(body) if crc_ok else None
            except json.JSONDecodeError:
                outcome = None
            if isinstance(outcome, dict):
                return outcome, start, False
    marker = data.find(END, records_start)
    return (None, marker, True) if marker >= 0 else (None, end, False)


def schema(dof: int = 6) -> dict:
    dt = record_dtype(dof)
    return {"format": FORMAT_VERSION, "dof": dof, "record_size": dt.itemsize,
            "dtype": [list(d) if len(d) == 2 else [d[0], d[1], list(d[2])] for d in dt.descr]}


class _Writer(threading.Thread):
    """Appends byte blocks to the file and fsyncs after each; exits on None."""

    def __init__(self, f):
        super().__init__(name="gac-recorder", daemon=True)
        self.f = f
        self.q: queue.SimpleQueue = queue.SimpleQueue()
        self.error: BaseException | None = None
        self.bytes_written = 0

    def run(self):
        while True:
            item = self.q.get()
            if item is None:
                return
            try:
                self.f.write(item)
                self.f.flush()
                os.fsync(self.f.fileno())
                self.bytes_written += len(item)
            except BaseException as e:  # noqa: BLE001 - reported to the loop, never raised in the thread
                self.error = e
                return


class EpisodeRecorder:
    """Records one episode. ``row()`` gives the next record to fill; ``commit()`` makes it count."""

    def __init__(self, path: str | Path, meta: dict, flush_s: float = 0.1, block_rows: int = 256, dof: int = 6):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.meta = meta
        self.flush_s = min(flush_s, 0.1)
        self._f = open(self.path, "xb")  # exclusive: an existing recording is never overwritten
        header = json.dumps({"schema": schema(dof), "meta": meta}, default=str).encode()
        size = -(-(len(MAGIC) + 4 + len(header)) // HEADER_ALIGN) * HEADER_ALIGN
        try:
            self._f.write(MAGIC + size.to_bytes(4, "little") + header.ljust(size - len(MAGIC) - 4, b" "))
            self._f.flush()
            os.fsync(self._f.fileno())
        except OSError:  # (a full disk): no header, no recording: leave no empty file behind
            try:
                self._f.close()
            except OSError:
                pass
            self.path.unlink(missing_ok=True)
            raise
        self.dtype = record_dtype(dof)
        self._block = np.zeros(block_rows, dtype=self.dtype)
        self._raw = self._block.view(np.uint8).reshape(block_rows, self.dtype.itemsize)
        self._crc = self._block["crc"]
        self._n = 0
        self.records = 0
        self._last_flush = time.monotonic()
        self._writer = _Writer(self._f)
        self._writer.start()
        self.closed = False

    def row(self) -> np.void:
        return self._block[self._n]

    def commit(self, now: float | None = None) -> None:
        i = self._n
        self._crc[i] = zlib.crc32(self._raw[i, :-4])  # straight from the row's buffer, no copy
        self._n += 1
        self.records += 1
        now = time.monotonic() if now is None else now
        if self._n == len(self._block) or now - self._last_flush >= self.flush_s:
            self._flush(now)

    def _flush(self, now: float) -> None:
        if self._writer.error is not None:
            raise OSError(f"{self.path}: recording failed: {self._writer.error}")
        n = self._n
        if n:
            self._writer.q.put(self._raw[:n].tobytes())  # one copy per flush; the writer thread writes + fsyncs
            self._n = 0
        self._last_flush = now

    def close(self, outcome: dict) -> None:
        """Flush what is left, append the outcome trailer, fsync, close."""
        if self.closed:
            return
        self._flush(time.monotonic())
        self._writer.q.put(None)
        self._writer.join()
        if self._writer.error is not None:  # the last blocks did not reach the disk: no trailer, the caller is told
            self._f.close()
            self.closed = True
            raise OSError(f"{self.path}: recording failed: {self._writer.error}")
        self._f.write(pack_trailer({**outcome, "records": self.records}))
        self._f.flush()
        os.fsync(self._f.fileno())
        self._f.close()
        self.closed = True
        log.info("episode_recorded", path=str(self.path), records=self.records, success=outcome.get("success"))

    @staticmethod
    def amend_outcome(path: str | Path, **updates) -> dict:
        """Rewrite a closed episode's outcome trailer with ``updates`` (e.g. an operator's mark after the episode
        ended); the records stay as they are. Returns the new outcome; OSError/ValueError if there is no trailer."""
        path = Path(path)
        with open(path, "r+b") as f:
            data = f.read()
            hsize = int.from_bytes(data[8:12], "little") if data[:8] == MAGIC else len(data)
            try:
                fmt = json.loads(data[12:hsize].decode().rstrip()).get("schema", {}).get("format", 1)
            except (UnicodeDecodeError, json.JSONDecodeError):
                raise ValueError(f"{path}: unreadable header") from None
            old, start, damaged = parse_trailer(data, hsize, fmt)
            if old is None:
                raise ValueError(f"{path}: no outcome trailer" + (" (it is damaged)" if damaged else
                                                                  " (the recording was cut off)"))
            outcome = {**old, **updates}
            f.seek(start)
            f.truncate()
            f.write(pack_trailer(outcome, fmt))
            f.flush()
            os.fsync(f.fileno())
        return outcome

    def abandon(self) -> None:
        """Flush and close without a trailer (the episode stays marked incomplete)."""
        if self.closed:
            return
        self._flush(time.monotonic())
        self._writer.q.put(None)
        self._writer.join()
        self._f.close()
        self.closed = True


def check_writable_dir(path: str | Path) -> Path:
    """The folder recordings go to, made if need be; ConfigError (before any motion) if it cannot take files."""
    import tempfile

    from gac_runtime.common.errors import ConfigError

    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".gac_write_test_"):
            pass
    except OSError as e:
        raise ConfigError("record.dir", "", f"cannot write recordings to {str(p)!r}: {e.strerror or e}") from None
    return p
