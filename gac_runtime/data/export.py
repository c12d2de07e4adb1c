"""Datasets out: recorded episodes as LeRobotDataset v3 (parquet) or robomimic's HDF5 (``gac dataset export``).

Both carry every episode's task, seed, law, mapping and its train/validation split (the split ``gac train`` uses:
``split_episodes`` with the same seed), and name every feature:

- observation.state = e_G (GCEV); observation.e_C, observation.q, observation.qdot, observation.wrench (T_e, tool
  axes) as their own features;
- action = the gain action a = h^-1(K_p, K_R) of the recording's ``action`` field; the applied gains beside it
  (gains.kp, gains.kr, gains.kd) and the gain source.

LeRobot v3 (as documented by LeRobot: meta/info.json with fps, features and path templates; data/chunk-000/
file-000.parquet with the frames; meta/episodes/chunk-000/file-000.parquet, one row per episode;
meta/tasks.parquet; meta/stats.json). robomimic: data/demo_i/{obs/<key>, actions, dones, rewards}, data.attrs
total and env_args, mask/train and mask/valid. pyarrow and h5py are the ``[export]`` extra.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gac_runtime.common.errors import UsageError
from gac_runtime.data.dataset import Dataset, DatasetError, Episode, split_episodes
from gac_runtime.transport.gain_protocol import SOURCES

LEROBOT_VERSION = "v3.0"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
AXES6 = ["x", "y", "z", "rx", "ry", "rz"]
JOINTS = [f"j{i}" for i in range(1, 7)]  # a 6-joint arm's; ``_names`` counts another arm's


def _names(names: list[str], width: int) -> list[str]:
    """A feature's per-element names; a joint feature's as many as the arm has joints (j1 .. jn)."""
    return [f"j{i}" for i in range(1, width + 1)] if names is JOINTS else names

# name -> (record field, names); every vector feature is float32
FEATURES = {
    "observation.state": ("e_G", [f"e_G.{a}" for a in AXES6]),
    "observation.e_C": ("e_C", [f"e_C.{a}" for a in AXES6]),
    "observation.q": ("q", JOINTS),
    "observation.qdot": ("qdot", JOINTS),
    "observation.wrench": ("wrench", ["fx", "fy", "fz", "tx", "ty", "tz"]),
    "action": ("action", ["a_kp_x", "a_kp_y", "a_kp_z", "a_kr_x", "a_kr_y", "a_kr_z"]),
    "gains.kp": ("kp", ["kp_x", "kp_y", "kp_z"]),
    "gains.kr": ("kr", ["kr_x", "kr_y", "kr_z"]),
    "gains.kd": ("kd", [f"kd.{a}" for a in AXES6]),
}
INDEX_FEATURES = {  # LeRobot's default features, and ours of the same kind
    "timestamp": "float32", "frame_index": "int64", "episode_index": "int64", "index": "int64", "task_index": "int64",
    "gains.source": "int64", "next.done": "bool",
}
FORMATS = ("npz", "lerobot", "hdf5")


def _episodes(root, success_only: bool, skipped: dict | None = None) -> list[Episode]:
    ds = Dataset(root, skip_unreadable=skipped is not None)
    eps = [ep for ep in ds.episodes(success_only) if len(ep)]
    if skipped is not None:
        skipped.update(ds.skipped)
    if not eps:
        raise DatasetError(f"{root}: no episodes with records to export" + (" (successful ones only)" if success_only else ""))
    return eps


def _fps(eps: list[Episode]) -> float:
    periods = {round(float(ep.meta.get("period_s", 0.008)), 9) for ep in eps}
    if len(periods) != 1:
        raise DatasetError(f"episodes recorded at different periods {sorted(periods)}: export them separately")
    return 1.0 / periods.pop()


def _episode_meta(ep: Episode) -> dict:
    m = ep.meta
    return {"task": str(m.get("task", "")), "seed": m.get("seed"), "law": m.get("law"), "mapping": m.get("mapping"),
            "gain_source": (ep.outcome or {}).get("gain_source", m.get("gain_source")), "success": ep.success,
            "source_file": ep.path.name}


def _tasks_table(tasks: list[str]):
    """meta/tasks.parquet as LeRobot writes it (``pandas.DataFrame({"task_index": ...}, index=tasks).to_parquet``):
    the task strings are the frame's index, so that its loader's ``tasks.iloc[task_index].name`` is the task, not the
    row number. Written without pandas: the index column and the ``pandas`` schema metadata pandas reads it by."""
    import pyarrow as pa

    meta = {"index_columns": ["__index_level_0__"],
            "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                                "metadata": {"encoding": "UTF-8"}}],
            "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
                         "metadata": None},
                        {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode",
                         "numpy_type": "object", "metadata": None}],
            "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.0"}
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "__index_level_0__": pa.array(tasks)})
    return table.replace_schema_metadata({b"pandas": json.dumps(meta).encode()})


def export_lerobot(root, out, *, success_only: bool = False, val_fraction: float = 0.1, seed: int = 0,
                   skip_unreadable: bool = False) -> dict:
    """LeRobotDataset v3 under ``out`` (one data file, one episodes file: chunk 000, file 000)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise UsageError(f"--out {out}: exists and is not empty (a LeRobot dataset is written into an empty folder)")
    skipped: dict | None = {} if skip_unreadable else None
    eps = _episodes(root, success_only, skipped)
    fps = _fps(eps)
    train_ids, val_ids = split_episodes(len(eps), val_fraction, seed)
    tasks = sorted({_episode_meta(ep)["task"] for ep in eps})
    task_index = {t: i for i, t in enumerate(tasks)}

    columns: dict[str, list] = {k: [] for k in list(FEATURES) + list(INDEX_FEATURES)}
    ep_rows, start, val_set = [], 0, {int(i) for i in val_ids}
    for i, ep in enumerate(eps):
        r, n = ep.records, len(ep)
        for name, (field, _) in FEATURES.items():
            columns[name].append(np.asarray(r[field], dtype=np.float32))
        t = r["t"] - r["t"][0]
        em = _episode_meta(ep)
        columns["timestamp"].append(t.astype(np.float32))
        columns["frame_index"].append(np.arange(n, dtype=np.int64))
        columns["episode_index"].append(np.full(n, i, dtype=np.int64))
        columns["index"].append(np.arange(start, start + n, dtype=np.int64))
        columns["task_index"].append(np.full(n, task_index[em["task"]], dtype=np.int64))
        columns["gains.source"].append(r["source"].astype(np.int64))
        done = np.zeros(n, dtype=bool)
        done[-1] = True
        columns["next.done"].append(done)
        ep_rows.append({"episode_index": i, "tasks": [em["task"]], "length": n, "data/chunk_index": 0, "data/file_index": 0,
                        "dataset_from_index": start, "dataset_to_index": start + n, "meta/episodes/chunk_index": 0,
                        "meta/episodes/file_index": 0, "split": "validation" if i in val_set else "train",
                        "success": em["success"], "seed": -1 if em["seed"] is None else int(em["seed"]),
                        "law": str(em["law"]), "mapping": json.dumps(em["mapping"]), "gain_source": str(em["gain_source"]),
                        "source_file": em["source_file"]})
        start += n
    data = {k: np.concatenate(v) for k, v in columns.items()}

    arrays, features = {}, {}
    for name, (_, names) in FEATURES.items():
        a = data[name]
        arrays[name] = pa.FixedSizeListArray.from_arrays(pa.array(a.reshape(-1)), a.shape[1])
        features[name] = {"dtype": "float32", "shape": [a.shape[1]], "names": _names(names, a.shape[1])}
    for name, dtype in INDEX_FEATURES.items():
        arrays[name] = pa.array(data[name])
        features[name] = {"dtype": dtype, "shape": [1], "names": None}
    features["gains.source"]["names"] = list(SOURCES)
    (out / "meta" / "episodes" / "chunk-000").mkdir(parents=True, exist_ok=True)
    (out / "data" / "chunk-000").mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table(arrays), out / DATA_PATH.format(chunk_index=0, file_index=0))
    pq.write_table(pa.Table.from_pylist(ep_rows), out / EPISODES_PATH.format(chunk_index=0, file_index=0))
    pq.write_table(_tasks_table(tasks), out / "meta" / "tasks.parquet")
    stats = {}  # every numeric feature, as LeRobot's compute_episode_stats gives them (strings have none)
    for name in list(FEATURES) + list(INDEX_FEATURES):
        a = data[name].astype(np.float64).reshape(len(data[name]), -1)
        stats[name] = {"min": a.min(0).tolist(), "max": a.max(0).tolist(), "mean": a.mean(0).tolist(),
                       "std": a.std(0).tolist(), "count": [int(len(a))]}
    (out / "meta" / "stats.json").write_text(json.dumps(stats, indent=2))
    n_train = len(train_ids)
    info = {
        "codebase_version": LEROBOT_VERSION, "robot_type": eps[0].meta.get("robot", "lrmate200id7l"),
        "total_episodes": len(eps), "total_frames": int(start), "total_tasks": len(tasks), "chunks_size": 1000,
        "data_files_size_in_mb": 100, "video_files_size_in_mb": 500, "fps": fps,
        "splits": {"train": f"0:{len(eps)}"},  # LeRobot's convention (a range); our split: per episode, and below
        "data_path": DATA_PATH, "video_path": None, "features": features,
        "gac": {"source": str(root), "split_seed": seed, "val_fraction": val_fraction,
                "train_episodes": sorted(int(i) for i in train_ids), "validation_episodes": sorted(int(i) for i in val_ids),
                "action": "h^-1(K_p, K_R) of the recorded gains (the recording's action field)"},
    }
    (out / "meta" / "info.json").write_text(json.dumps(info, indent=2))
    return {"episodes": len(eps), "samples": int(start), "out": str(out), "train": n_train, "validation": len(val_ids),
            "skipped": skipped or {}}


def export_hdf5(root, out, *, success_only: bool = False, val_fraction: float = 0.1, seed: int = 0,
                skip_unreadable: bool = False) -> dict:
    """robomimic's layout: data/demo_i/{obs, actions, dones, rewards}, mask/{train, valid}, env_args."""
    import h5py

    skipped: dict | None = {} if skip_unreadable else None
    eps = _episodes(root, success_only, skipped)
    fps = _fps(eps)
    train_ids, val_ids = split_episodes(len(eps), val_fraction, seed)
    total = 0
    with h5py.File(out, "w") as f:
        data = f.create_group("data")
        for i, ep in enumerate(eps):
            r, n = ep.records, len(ep)
            g = data.create_group(f"demo_{i}")
            g.attrs["num_samples"] = n
            for k, v in _episode_meta(ep).items():
                g.attrs[k] = json.dumps(v) if isinstance(v, dict) or v is None else v
            obs = g.create_group("obs")
            for name, (field, names) in FEATURES.items():
                if name.startswith("observation."):
                    key = "e_G" if name == "observation.state" else name.split(".", 1)[1]
                    obs.create_dataset(key, data=np.asarray(r[field], dtype=np.float64))
                    obs[key].attrs["names"] = json.dumps(_names(names, r[field].shape[1]))
            for key in ("kp", "kr", "kd"):
                obs.create_dataset(f"gains_{key}", data=np.asarray(r[key], dtype=np.float64))
            g.create_dataset("actions", data=np.asarray(r["action"], dtype=np.float64))
            dones = np.zeros(n, dtype=np.int64)
            dones[-1] = 1
            g.create_dataset("dones", data=dones)
            rewards = np.zeros(n)
            rewards[-1] = float(ep.success)
            g.create_dataset("rewards", data=rewards)
            total += n
        data.attrs["total"] = total
        m = eps[0].meta
        data.attrs["env_args"] = json.dumps({"env_name": str(m.get("task", "")), "type": "gac_runtime",
                                             "env_kwargs": {"law": m.get("law"), "period_s": 1.0 / fps,
                                                            "mapping": m.get("mapping"), "link": m.get("link")}})
        mask = f.create_group("mask")
        mask.create_dataset("train", data=np.array([f"demo_{i}" for i in sorted(train_ids)], dtype="S"))
        mask.create_dataset("valid", data=np.array([f"demo_{i}" for i in sorted(val_ids)], dtype="S"))
    return {"episodes": len(eps), "samples": total, "out": str(out), "train": len(train_ids), "validation": len(val_ids),
            "skipped": skipped or {}}
