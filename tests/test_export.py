"""Datasets out (issue 12): LeRobotDataset v3 checked against the documented layout and round-tripped with pyarrow;
robomimic's HDF5 layout round-tripped with h5py. Both carry task, seed, law, mapping and the train/validation split."""

import json

import numpy as np
import pytest

from gac_runtime.core.mapping import PAPER_MAPPING
from gac_runtime.data.dataset import read_episode, split_episodes
from gac_runtime.data.recorder import EpisodeRecorder

from conftest import gac, gac_here

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")
h5py = pytest.importorskip("h5py")

# LeRobotDataset v3 as LeRobot documents it (lerobot/datasets/utils.py, the v3 blog post): what a reader relies on
V3_INFO_KEYS = {"codebase_version", "robot_type", "total_episodes", "total_frames", "total_tasks", "chunks_size",
                "data_files_size_in_mb", "video_files_size_in_mb", "fps", "splits", "data_path", "video_path", "features"}
V3_DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
V3_EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
V3_DEFAULT_FEATURES = {"timestamp": "float32", "frame_index": "int64", "episode_index": "int64", "index": "int64",
                       "task_index": "int64"}
V3_EPISODE_COLUMNS = {"episode_index", "tasks", "length", "data/chunk_index", "data/file_index", "dataset_from_index",
                      "dataset_to_index", "meta/episodes/chunk_index", "meta/episodes/file_index"}
V3_STATS = {"min", "max", "mean", "std", "count"}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """Six episodes of two tasks (lengths 40..90, one failure), recorded by the runtime's recorder."""
    root = tmp_path_factory.mktemp("rec")
    rng = np.random.default_rng(0)
    for i in range(6):
        meta = {"task": "default" if i < 4 else "case1", "law": "gac", "period_s": 0.008, "seed": 100 + i,
                "mapping": PAPER_MAPPING.to_dict(), "gain_source": "ExpertSource", "link": "gac"}
        rec = EpisodeRecorder(root / f"ep{i:03d}.gacrec", meta, 0.1)
        n = 40 + 10 * i
        for k in range(n):
            r = rec.row()
            r["t"] = 2.0 + k * 0.008  # recording starts 2 s into the loop
            r["tick"], r["robot_seq"], r["source"] = k, k + 5, 1
            r["e_G"], r["e_C"] = rng.normal(size=6), rng.normal(size=6)
            r["q"], r["qdot"], r["wrench"] = rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
            a = rng.uniform(-1, 1, 6)
            r["action"], k6 = a, PAPER_MAPPING.gains(a)
            r["kp"], r["kr"], r["kd"] = k6[:3], k6[3:], PAPER_MAPPING.damping(k6)
            r["g"] = r["g_d"] = np.eye(4)
            rec.commit()
        rec.close({"success": i != 2, "stop_reason": "success" if i != 2 else "stuck"})
    return root


def test_lerobot_v3_export_matches_the_documented_layout_and_round_trips(recorded, tmp_path):
    out = tmp_path / "lr"
    r = gac("dataset", "export", str(recorded), "--format", "lerobot", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "6 episodes (5 train, 1 validation)" in r.stdout
    info = json.loads((out / "meta" / "info.json").read_text())
    assert V3_INFO_KEYS <= set(info) and info["codebase_version"] == "v3.0" and info["fps"] == pytest.approx(125.0)
    assert info["data_path"] == V3_DATA_PATH and info["total_episodes"] == 6 and info["total_tasks"] == 2
    feats = info["features"]
    for name, dtype in V3_DEFAULT_FEATURES.items():
        assert feats[name]["dtype"] == dtype and feats[name]["shape"] == [1]
    for name in ("observation.state", "observation.e_C", "observation.q", "observation.qdot", "observation.wrench", "action",
                 "gains.kp", "gains.kr", "gains.kd"):
        f = feats[name]  # every feature named, one name per element
        assert f["dtype"] == "float32" and len(f["names"]) == f["shape"][0] and all(isinstance(n, str) for n in f["names"])
    assert feats["observation.state"]["names"][0] == "e_G.x"

    data = pq.read_table(out / V3_DATA_PATH.format(chunk_index=0, file_index=0))
    episodes = pq.read_table(out / V3_EPISODES_PATH.format(chunk_index=0, file_index=0)).to_pylist()
    tasks = pq.read_table(out / "meta" / "tasks.parquet").to_pylist()
    stats = json.loads((out / "meta" / "stats.json").read_text())
    assert set(data.column_names) == set(feats)
    assert data.num_rows == info["total_frames"] == sum(40 + 10 * i for i in range(6))
    assert np.array_equal(data.column("index").to_numpy(), np.arange(data.num_rows))
    assert V3_EPISODE_COLUMNS <= set(episodes[0]) and len(episodes) == 6
    assert {t["__index_level_0__"] for t in tasks} == {"default", "case1"}
    # every numeric feature has its stats, as LeRobot computes them (gains.source and next.done were missing)
    assert set(stats) == set(feats) and all(V3_STATS <= set(s) for s in stats.values())
    # the task of a frame as LeRobot's loader finds it: its tasks table read by pandas (load_tasks), the frame's task
    # string its row's index (``tasks.iloc[task_index].name``; the export's task column read back as 0, 1 before)
    pd = pytest.importorskip("pandas")
    table = pd.read_parquet(out / "meta" / "tasks.parquet")
    by_frame = [table.iloc[int(i)].name for i in data.column("task_index").to_numpy()]
    assert set(by_frame) == {"default", "case1"} and by_frame.count("case1") == sum(
        e["length"] for e in episodes if e["tasks"] == ["case1"])
    assert int(table.loc["default"].task_index) == tasks[[t["__index_level_0__"] for t in tasks].index("default")]["task_index"]

    # one episode, field by field, against its recording (float32 in the export)
    ep = episodes[3]
    src = read_episode(recorded / "ep003.gacrec").records
    rows = slice(ep["dataset_from_index"], ep["dataset_to_index"])
    state = np.stack(data.column("observation.state").to_numpy(zero_copy_only=False)[rows])
    np.testing.assert_allclose(state, src["e_G"], rtol=1e-6, atol=1e-6)
    action = np.stack(data.column("action").to_numpy(zero_copy_only=False)[rows])
    np.testing.assert_allclose(action, src["action"], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(np.stack(data.column("gains.kp").to_numpy(zero_copy_only=False)[rows]), src["kp"], rtol=1e-6)
    ts = data.column("timestamp").to_numpy()[rows]
    assert ts[0] == 0.0 and ts[-1] == pytest.approx((len(src) - 1) * 0.008, rel=1e-5)  # from the episode's start
    assert data.column("next.done").to_numpy(zero_copy_only=False)[rows][-1]
    assert ep["length"] == len(src) and ep["seed"] == 103 and ep["law"] == "gac" and ep["tasks"] == ["default"]
    assert json.loads(ep["mapping"]) == PAPER_MAPPING.to_dict()
    # the split is gac train's (same function, same seed)
    train, val = split_episodes(6, 0.1, 0)
    assert {e["episode_index"] for e in episodes if e["split"] == "validation"} == set(val.tolist())
    assert info["splits"] == {"train": "0:6"} and info["gac"]["validation_episodes"] == sorted(val.tolist())
    assert ep["success"] is True and episodes[2]["success"] is False


def test_robomimic_hdf5_export_round_trips(recorded, tmp_path):
    out = tmp_path / "demo.hdf5"
    r = gac("dataset", "export", str(recorded), "--format", "hdf5", "--out", str(out), "--success-only")
    assert r.returncode == 0, r.stderr
    with h5py.File(out, "r") as f:
        demos = sorted(f["data"].keys(), key=lambda s: int(s.split("_")[1]))
        assert demos == [f"demo_{i}" for i in range(5)]  # the failure left out
        assert f["data"].attrs["total"] == sum(40 + 10 * i for i in range(6) if i != 2)
        env = json.loads(f["data"].attrs["env_args"])
        assert env["env_name"] == "default" and env["env_kwargs"]["law"] == "gac"
        d = f["data/demo_2"]  # the fourth recording (ep003), the third kept
        src = read_episode(recorded / "ep003.gacrec").records
        np.testing.assert_array_equal(d["obs/e_G"][()], src["e_G"])
        np.testing.assert_array_equal(d["actions"][()], src["action"])
        np.testing.assert_array_equal(d["obs/gains_kp"][()], src["kp"])
        assert d["dones"][-1] == 1 and d["dones"][()].sum() == 1 and d.attrs["num_samples"] == len(src)
        assert d.attrs["seed"] == 103 and d.attrs["task"] == "default" and json.loads(d.attrs["mapping"])["damping_factor"] == 8.0
        train = {x.decode() for x in f["mask/train"][()]}
        valid = {x.decode() for x in f["mask/valid"][()]}
        assert not train & valid and train | valid == set(demos) and len(valid) == 1


def test_export_mistakes_are_one_line(recorded, tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    r = gac_here("dataset", "export", str(recorded), "--format", "lerobot", "--out", str(tmp_path / "full"))
    assert r.returncode == 2 and "not empty" in r.stderr and "Traceback" not in r.stderr
    r = gac_here("dataset", "export", str(recorded), "--format", "hdf5", "--val-fraction", "1.5")
    assert r.returncode == 2 and "--val-fraction" in r.stderr and "Traceback" not in r.stderr
    r = gac_here("dataset", "export", str(recorded), "--format", "parquet")
    assert r.returncode == 2 and "invalid choice" in r.stderr
