"""The recorder never loses data: round trip, torn tail, CRC, kill -9 of a recording runtime, collection."""

import json
import signal
import subprocess
import sys

import numpy as np
import pytest

from gac_runtime.data.dataset import Dataset, DatasetError, export_npz, read_episode, verify
from gac_runtime.data.recorder import RECORD_SIZE, EpisodeRecorder

from conftest import ENV


def gac(*args):
    return [sys.executable, "-m", "gac_runtime", *args]


def write(path, n, outcome=None, flush_s=0.1, t0=0.0):
    rec = EpisodeRecorder(path, {"task": "unit", "seed": 3}, flush_s)
    for i in range(n):
        r = rec.row()
        r["t"] = t0 + i * 0.008
        r["tick"] = i
        r["robot_seq"] = i + 10
        r["e_G"] = np.arange(6) * i
        r["action"] = np.full(6, 0.01 * i)
        r["g"] = np.eye(4)
        rec.commit()
    if outcome is not None:
        rec.close(outcome)
    else:
        rec.abandon()
    return rec


def test_dataset_info_reports_the_recordings_own_duration(tmp_path):
    """Issue 12: a recording started 5 s into the loop reported 5 s more than it holds."""
    from gac_runtime.data.dataset import verify

    write(tmp_path / "a.gacrec", 125, {"success": True, "task": "unit"}, t0=5.0)  # 125 records of 8 ms: 1.0 s
    assert verify(tmp_path)["details"][0]["duration_s"] == pytest.approx(1.0)
    r = subprocess.run(gac("dataset", "info", str(tmp_path)), capture_output=True, text=True, timeout=60, env=ENV)
    assert r.returncode == 0 and "125 records, 1.00 s" in r.stdout, r.stdout + r.stderr


def test_a_closed_episode_takes_a_late_operator_mark_and_keeps_its_records(tmp_path):
    p = tmp_path / "a.gacrec"
    write(p, 300, {"success": True, "task": "unit", "operator_mark": None})
    before = read_episode(p)
    out = EpisodeRecorder.amend_outcome(p, operator_mark=False)
    after = read_episode(p)
    assert out["operator_mark"] is False and after.outcome["operator_mark"] is False and after.outcome["success"] is True
    assert after.complete and np.array_equal(after.records, before.records)
    size = p.stat().st_size
    EpisodeRecorder.amend_outcome(p, operator_mark=True)  # again: the trailer is replaced, not appended
    assert read_episode(p).outcome["operator_mark"] is True and p.stat().st_size == size - 1  # "false" -> "true"
    cut = tmp_path / "cut.gacrec"
    write(cut, 10)  # abandoned: no trailer
    with pytest.raises(ValueError, match="no outcome trailer"):
        EpisodeRecorder.amend_outcome(cut, operator_mark=True)


def test_round_trip(tmp_path):
    p = tmp_path / "a.gacrec"
    write(p, 1000, {"success": True, "task": "unit"})
    ep = read_episode(p)
    assert ep.complete and ep.success and ep.outcome["records"] == 1000
    assert ep.meta == {"task": "unit", "seed": 3}
    assert len(ep) == 1000 and np.array_equal(ep.records["tick"], np.arange(1000))
    assert np.allclose(ep.records["e_G"][7], np.arange(6) * 7)
    assert ep.torn_bytes == 0 and ep.bad_crc == []


def test_torn_last_record_is_dropped_and_marked_incomplete(tmp_path):
    p = tmp_path / "b.gacrec"
    write(p, 50, {"success": True})
    data = p.read_bytes()
    header = int.from_bytes(data[8:12], "little")
    cut = header + 40 * RECORD_SIZE + RECORD_SIZE // 3  # 40 whole records and a third of one, no trailer
    p.write_bytes(data[:cut])
    ep = read_episode(p)
    assert not ep.complete and len(ep) == 40 and ep.torn_bytes == RECORD_SIZE // 3
    rep = verify(tmp_path)
    assert rep["incomplete"] == 1 and rep["records"] == 40 and rep["unreadable"] == 0


def test_corrupted_record_fails_its_crc(tmp_path):
    p = tmp_path / "c.gacrec"
    write(p, 30, {"success": False})
    data = bytearray(p.read_bytes())
    header = int.from_bytes(data[8:12], "little")
    data[header + 12 * RECORD_SIZE + 20] ^= 0xFF
    p.write_bytes(bytes(data))
    ep = read_episode(p)
    assert ep.bad_crc == [12] and len(ep) == 29 and ep.complete
    assert verify(tmp_path)["bad_crc"] == 1


def test_an_existing_recording_is_never_overwritten(tmp_path):
    p = tmp_path / "d.gacrec"
    write(p, 5, {"success": True})
    with pytest.raises(FileExistsError):
        EpisodeRecorder(p, {})
    assert len(read_episode(p)) == 5


def test_not_a_recording(tmp_path):
    p = tmp_path / "x.gacrec"
    p.write_bytes(b"hello world, not a recording")
    with pytest.raises(DatasetError, match="not a gac recording"):
        read_episode(p)


def test_kill_9_of_a_recording_runtime_loses_at_most_the_last_100_ms(tmp_path):
    out = tmp_path / "ds"
    run = subprocess.Popen(gac("--log-level", "warning", "run", "--link", "sim", "--pacing", "fixed_rate", "--gain-port", "0",
                               "--record", str(out), "--record-auto"), stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=ENV)
    t_last = 0.0
    for line in run.stdout:
        if line.startswith("t="):
            t_last = float(line[2:7])
            if t_last >= 1.0:
                break
    run.send_signal(signal.SIGKILL)
    run.wait()
    r = subprocess.run(gac("dataset", "verify", str(out), "--details"), capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    rep = json.loads(r.stdout)
    assert rep["episodes"] == 1 and rep["incomplete"] == 1 and rep["unreadable"] == 0 and rep["bad_crc"] == 0
    ep = next(Dataset(out).episodes())
    # the tick printed at t_last was recorded before it was printed; everything older than 100 ms is on disk
    assert ep.records["t"][-1] >= t_last - 0.1 - 0.008
    assert np.all(np.diff(ep.records["tick"]) == 1)
    assert rep["seq_gaps"] == 0


@pytest.mark.long(11)
def test_collect_produces_a_dataset_the_reader_loads(tmp_path):
    out = tmp_path / "demo"
    r = subprocess.run(gac("collect", "--task", "default", "--episodes", "4", "--workers", "2", "--out", str(out),
                           "--summary-json", str(tmp_path / "c.json")), capture_output=True, text=True, timeout=300, env=ENV)
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((tmp_path / "c.json").read_text())
    assert s["episodes"] == 4 and s["runtime_episodes"] == 4 and s["samples"] > 400
    arrays = Dataset(out).arrays(("e_G", "action", "source", "kp"), success_only=False)
    assert arrays["e_G"].shape[1] == 6 and len(arrays["e_G"]) == s["samples"]
    assert np.all(np.abs(arrays["action"]) <= 1.0 + 1e-9)
    assert np.all(arrays["source"] == 1)  # every recorded tick ran on the expert's UDP gains
    assert len(np.unique(arrays["episode"])) == 4
    eps = list(Dataset(out).episodes())
    assert all(ep.complete for ep in eps) and {ep.meta["gains"] for ep in eps} == {"scripted_expert"}
    rep = export_npz(out, tmp_path / "demo.npz")
    z = np.load(tmp_path / "demo.npz")
    assert z["e_G"].shape == (rep["samples"], 6) and z["episode_success"].shape == (4,)
    assert {ep.meta["seed"] for ep in eps} == {0, 1000}  # numbers stay numbers in --meta
    # the same folder again: refused (it would reuse the seeds), unless --continue, which moves the seeds on
    again = subprocess.run(gac("collect", "--episodes", "2", "--workers", "1", "--out", str(out)), capture_output=True,
                           text=True, timeout=60, env=ENV)
    assert again.returncode == 2 and "already holds 4 episodes" in again.stderr
    more = subprocess.run(gac("collect", "--episodes", "2", "--workers", "1", "--out", str(out), "--continue",
                              "--summary-json", str(tmp_path / "c2.json")), capture_output=True, text=True, timeout=300, env=ENV)
    assert more.returncode == 0, more.stderr
    assert json.loads((tmp_path / "c2.json").read_text())["first_seed"] == 2000
    starts = {tuple(np.round(ep.records["q"][0], 6)) for ep in Dataset(out).episodes()}
    assert len(starts) == 6  # six episodes, six different start poses


def test_evaluation_never_starts_from_a_training_start():
    """Collection draws starts from (seed, i); evaluation from (seed, i, 1): equal seeds, different streams."""
    from gac_runtime.control.task import load_task
    from gac_runtime.emulator.config import EmulatorConfig
    from gac_runtime.emulator.controller import EmulatedController
    from gac_runtime.robots import LRMATE200ID7L

    task = load_task("default")
    train = EmulatedController(LRMATE200ID7L, EmulatorConfig(), task, seed=1000)  # collect worker 1, episode 0
    test = EmulatedController(LRMATE200ID7L, EmulatorConfig(seed_stream="test"), task, seed=1000)  # eval trial 0
    q_train, q_test = train.start_session().q, test.start_session().q
    assert np.max(np.abs(np.array(q_train) - np.array(q_test))) > 1e-3


@pytest.mark.parametrize("where", ["file", "under_file", "proc"])
def test_a_bad_record_path_is_refused_before_any_motion(tmp_path, where):
    import subprocess
    import sys

    f = tmp_path / "a_file"
    f.write_text("x")
    path = {"file": str(f), "under_file": str(f / "sub"), "proc": "/proc/gac_no_such/rec"}[where]
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "error", "run", "--link", "sim", "--quiet",
                        "--no-gain-channel", "--record", path, "--record-auto"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "cannot write recordings to" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_a_write_error_mid_run_stops_recording_not_the_loop(tmp_path, monkeypatch):
    import errno
    import os

    from gac_runtime.control.task import load_task
    from gac_runtime.runtime import Runtime, load_run_config, make_robot

    calls = {"n": 0}
    real_fsync = os.fsync

    def full_disk(fd):
        calls["n"] += 1
        if calls["n"] > 1:  # the header went out; then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", full_disk)
    cfg = load_run_config(overrides={"link.kind": "sim", "gain_channel.enabled": False, "record.dir": str(tmp_path / "rec"),
                                     "record.auto": True})
    task = load_task("default")
    s = Runtime(cfg, make_robot(cfg, task), task).run()
    assert s.success  # the episode went on to the end, safely
    assert s.recording_error is not None and "No space left" in s.recording_error
    assert s.to_dict()["recording_error"] == s.recording_error


def _trailer_start(data: bytes) -> int:
    from gac_runtime.data.recorder import END

    return data.find(END, int.from_bytes(data[8:12], "little"))


@pytest.mark.parametrize("damage", ["flip", "cut"])
def test_a_damaged_trailer_is_damage_not_an_incomplete_episode_and_verify_fails(tmp_path, damage):
    """Issue 24.7: a flipped byte or a cut in the trailer made the episode INCOMPLETE and `dataset verify` exited 0."""
    p = tmp_path / "t.gacrec"
    write(p, 40, {"success": True})
    data = bytearray(p.read_bytes())
    start = _trailer_start(bytes(data))
    if damage == "flip":
        data[start + 12] ^= 0x20  # inside the outcome's JSON
    else:
        data = data[: start + 15]  # cut inside the trailer
    p.write_bytes(bytes(data))
    ep = read_episode(p)
    assert ep.trailer_damaged and not ep.complete and len(ep) == 40 and ep.bad_crc == []
    rep = verify(tmp_path)
    assert rep["damaged_trailers"] == 1
    for action in ("verify", "info"):
        r = subprocess.run(gac("dataset", action, str(tmp_path)), capture_output=True, text=True, timeout=60)
        assert r.returncode == 1, (action, r.stdout, r.stderr)
    assert "damaged trailers" in r.stderr or "DAMAGED" in r.stdout


def test_a_flipped_record_byte_makes_verify_and_info_fail(tmp_path):
    p = tmp_path / "c.gacrec"
    write(p, 30, {"success": True})
    data = bytearray(p.read_bytes())
    data[int.from_bytes(data[8:12], "little") + 3 * RECORD_SIZE + 20] ^= 0xFF
    p.write_bytes(bytes(data))
    for action in ("verify", "info"):
        r = subprocess.run(gac("dataset", action, str(tmp_path)), capture_output=True, text=True, timeout=60)
        assert r.returncode == 1, (action, r.stdout, r.stderr)


@pytest.mark.parametrize("fmt", ["npz", "hdf5", "lerobot"])
def test_one_unreadable_file_names_itself_and_skip_unreadable_exports_the_rest(tmp_path, fmt):
    """One file with a bad header made `dataset export` export nothing, the intact episodes beside it included."""
    d = tmp_path / "ds"
    for i in range(3):
        write(d / f"ok{i}.gacrec", 20 + i, {"success": True})
    bad = d / "bad.gacrec"
    write(bad, 20, {"success": True})
    b = bytearray(bad.read_bytes())
    b[20] = ord("{")  # the header's JSON broken
    bad.write_bytes(bytes(b))
    out = tmp_path / ("x.npz" if fmt == "npz" else "x.hdf5" if fmt == "hdf5" else "x_lerobot")
    r = subprocess.run(gac("dataset", "export", str(d), "--format", fmt, "--out", str(out)), capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "bad.gacrec" in r.stderr and "--skip-unreadable" in r.stderr
    r = subprocess.run(gac("dataset", "export", str(d), "--format", fmt, "--out", str(out), "--skip-unreadable"),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "skipped" in r.stdout and "bad.gacrec" in r.stdout and "exported 3 episodes" in r.stdout, r.stdout
