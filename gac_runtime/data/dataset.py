"""Reading recorded episodes: numpy arrays per episode or concatenated, verification, export to .npz."""

from __future__ import annotations

import json
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gac_runtime.common.errors import DatasetError
from gac_runtime.common.log import get_logger
from gac_runtime.data.recorder import FORMAT_VERSION, FORMAT_VERSIONS, MAGIC, RECORD_DTYPE, parse_trailer, record_dtype

SUFFIX = ".gacrec"
log = get_logger(__name__)


@dataclass
class Episode:
    path: Path
    meta: dict
    outcome: dict | None  # None: no trailer (the recording was cut off)
    records: np.ndarray  # structured, record_dtype(dof) (an older format's converted); torn/bad-CRC tail dropped
    torn_bytes: int = 0  # bytes of a partial last record, dropped
    bad_crc: list[int] = field(default_factory=list)  # indices of records whose CRC failed (dropped)
    format: int = FORMAT_VERSION  # the file's recording format (1: no action_cmd recorded)
    trailer_damaged: bool = False  # a trailer was written (its marker is there) but does not read: damaged, not cut off

    @property
    def complete(self) -> bool:
        return self.outcome is not None

    @property
    def success(self) -> bool:
        return bool(self.outcome and self.outcome.get("success"))

    def __len__(self) -> int:
        return len(self.records)


def read_episode(path: str | Path) -> Episode:
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise DatasetError(f"{path}: cannot read: {e.strerror}") from None
    if len(data) < 12 or data[:8] != MAGIC:
        raise DatasetError(f"{path}: not a gac recording (bad magic)")
    hsize = int.from_bytes(data[8:12], "little")
    if hsize > len(data):
        raise DatasetError(f"{path}: header of {hsize} B is longer than the file ({len(data)} B)")
    try:
        header = json.loads(data[12:hsize].decode().rstrip())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DatasetError(f"{path}: unreadable header: {e}") from None
    schema = header.get("schema", {})
    fmt = schema.get("format", 1)
    if fmt not in FORMAT_VERSIONS:
        raise DatasetError(f"{path}: recording format {fmt}; this version reads formats {list(FORMAT_VERSIONS)}")
    dof = schema.get("dof", 6)
    if not isinstance(dof, int) or isinstance(dof, bool) or not 1 <= dof <= 64 or (fmt < 4 and dof != 6):
        raise DatasetError(f"{path}: {dof!r} joints in a format-{fmt} recording; expected 6 (formats 1-3) or 1..64")
    dtype = record_dtype(dof, fmt)
    size = dtype.itemsize
    if schema.get("record_size") != size:
        raise DatasetError(f"{path}: record size {schema.get('record_size')} B, format {fmt} has {size} B")
    outcome, end, damaged = parse_trailer(data, hsize, fmt)
    body = data[hsize:end]
    n = len(body) // size
    torn = len(body) - n * size
    raw = np.frombuffer(body, dtype=np.uint8, count=n * size).reshape(n, size) if n else np.zeros((0, size), np.uint8)
    recs = np.frombuffer(body, dtype=dtype, count=n).copy() if n else np.zeros(0, dtype)
    ok = np.array([zlib.crc32(raw[i, :-4].tobytes()) == recs["crc"][i] for i in range(n)], dtype=bool)
    bad = [int(i) for i in np.flatnonzero(~ok)]
    recs = recs[ok]
    if dtype != record_dtype(dof):  # an older format: today's layout, the fields it did not record filled in
        recs = _upgrade(recs)
    return Episode(path, header.get("meta", {}), outcome, recs, torn, bad, fmt, damaged)


def _upgrade(recs: np.ndarray) -> np.ndarray:
    """Format-1 records in today's layout: action_cmd was not recorded, it takes the applied action (flagged by
    ``Episode.format``; training says so when it labels with it)."""
    out = np.zeros(len(recs), dtype=RECORD_DTYPE)
    for name in recs.dtype.names:
        out[name] = recs[name]
    out["action_cmd"] = recs["action"]
    return out


def episode_files(root: str | Path) -> list[Path]:
    root = Path(root)
    if root.is_file():
        return [root]
    if not root.is_dir():
        raise DatasetError(f"{root}: no such dataset directory")
    return sorted(root.rglob(f"*{SUFFIX}"))


class Dataset:
    """All episodes under one or more directories. ``skip_unreadable``: a file that does not read is left out (listed
    in ``skipped``, logged) instead of stopping the whole dataset."""

    def __init__(self, *roots: str | Path, skip_unreadable: bool = False):
        self.paths = [p for r in roots for p in episode_files(r)]
        self.skip_unreadable = skip_unreadable
        self.skipped: dict[str, str] = {}  # path -> why

    def episodes(self, success_only: bool = False):
        for p in self.paths:
            try:
                ep = read_episode(p)
            except DatasetError as e:
                if not self.skip_unreadable:
                    raise DatasetError(f"{e} (--skip-unreadable leaves it out and goes on with the rest)") from None
                if str(p) not in self.skipped:
                    log.warning("dataset_file_skipped", path=str(p), error=str(e))
                self.skipped[str(p)] = str(e)
                continue
            if success_only and not ep.success:
                continue
            yield ep

    def arrays(self, fields=("e_G", "e_C", "action"), success_only: bool = True) -> dict[str, np.ndarray]:
        """Concatenated arrays of the given fields, plus ``episode`` (index of each sample's episode)."""
        parts: dict[str, list] = {f: [] for f in fields}
        ep_idx = []
        first = None
        for i, ep in enumerate(self.episodes(success_only)):
            if first is None:
                first = ep
            elif any(ep.records.dtype[f].shape != first.records.dtype[f].shape for f in fields):
                raise DatasetError(f"{ep.path}: {ep.records.dtype['q'].shape[0]} joints, {first.path}: "
                                   f"{first.records.dtype['q'].shape[0]}; one dataset holds one arm's episodes")
            for f in fields:
                parts[f].append(ep.records[f])
            ep_idx.append(np.full(len(ep), i, dtype=np.int32))
        if not ep_idx:
            return {f: np.zeros((0,) + RECORD_DTYPE[f].shape) for f in fields} | {"episode": np.zeros(0, np.int32)}
        return {f: np.concatenate(v) for f, v in parts.items()} | {"episode": np.concatenate(ep_idx)}


def split_episodes(n: int, val_fraction: float = 0.1, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(train, validation) episode indices, by episode, seeded: the split ``gac train`` and the exports use."""
    order = np.random.default_rng(seed).permutation(n)
    n_val = max(1, int(round(val_fraction * n))) if n > 1 else 0
    return order[n_val:], order[:n_val]


def recording_duration(t: np.ndarray) -> float:
    """The recording's own duration, s: first record to last plus one period (``t`` counts from the loop's start)."""
    if len(t) == 0:
        return 0.0
    return float(t[-1] - t[0] + (np.median(np.diff(t)) if len(t) > 1 else 0.0))


def verify(root: str | Path) -> dict:
    """Per-episode report: records, robot-seq gaps, completeness, dropped bytes/records."""
    eps = []
    for p in episode_files(root):
        try:
            ep = read_episode(p)
        except DatasetError as e:
            eps.append({"path": str(p), "error": str(e)})
            continue
        seq = ep.records["robot_seq"].astype(np.int64)
        gaps = int(np.sum(np.diff(seq) > 1)) if len(seq) > 1 else 0
        eps.append({
            "path": str(p), "records": len(ep), "complete": ep.complete, "success": ep.success if ep.complete else None,
            "seq_gaps": gaps, "torn_bytes": ep.torn_bytes, "bad_crc": len(ep.bad_crc), "trailer_damaged": ep.trailer_damaged,
            "duration_s": recording_duration(ep.records["t"]),
        })
    ok = [e for e in eps if "error" not in e]
    return {
        "episodes": len(eps),
        "records": sum(e["records"] for e in ok),
        "complete": sum(e["complete"] for e in ok),
        "incomplete": sum(not e["complete"] for e in ok),
        "successes": sum(bool(e["success"]) for e in ok),
        "seq_gaps": sum(e["seq_gaps"] for e in ok),
        "bad_crc": sum(e["bad_crc"] for e in ok),
        "damaged_trailers": sum(e["trailer_damaged"] for e in ok),
        "unreadable": len(eps) - len(ok),
        "details": eps,
    }


def export_npz(root: str | Path, out: str | Path, success_only: bool = False, skip_unreadable: bool = False) -> dict:
    """Every field of every episode, concatenated, plus per-episode index and outcome arrays."""
    fields = [n for n in RECORD_DTYPE.names if n != "crc"]
    ds = Dataset(root, skip_unreadable=skip_unreadable)
    arrays = ds.arrays(fields, success_only=success_only)
    eps = list(ds.episodes(success_only))
    arrays["episode_success"] = np.array([ep.success for ep in eps], dtype=bool)
    arrays["episode_complete"] = np.array([ep.complete for ep in eps], dtype=bool)
    arrays["episode_path"] = np.array([str(ep.path) for ep in eps])
    np.savez_compressed(out, **arrays)
    return {"episodes": len(eps), "samples": int(len(arrays["episode"])), "out": str(out), "skipped": ds.skipped}
