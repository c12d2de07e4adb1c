"""Recording format 2 (issue 11 item 2): the gain source's commanded action beside the applied one; format 1 files
still read; training labels with the commanded action by default, the paper code's (t+1, t) pairing on request."""

import json
import subprocess
import sys
import zlib

import numpy as np
import pytest

from gac_runtime.data.dataset import Dataset, read_episode
from gac_runtime.data.recorder import HEADER_ALIGN, MAGIC, RECORD_DTYPES, END
from gac_runtime.learning.train import load_training_data


def write_format1(path, n):
    """A format-1 recording, byte for byte as 0.1-0.2 wrote them (no action_cmd)."""
    dt = RECORD_DTYPES[1]
    schema = {"format": 1, "record_size": dt.itemsize, "dtype": []}
    header = json.dumps({"schema": schema, "meta": {"task": "default", "law": "gac", "period_s": 0.008}}).encode()
    size = -(-(len(MAGIC) + 4 + len(header)) // HEADER_ALIGN) * HEADER_ALIGN
    recs = np.zeros(n, dtype=dt)
    recs["t"] = np.arange(n) * 0.008
    recs["tick"] = np.arange(n)
    recs["action"] = np.linspace(-0.5, 0.5, n)[:, None]
    raw = recs.view(np.uint8).reshape(n, dt.itemsize)
    for i in range(n):
        recs["crc"][i] = zlib.crc32(raw[i, :-4].tobytes())
    body = json.dumps({"success": True, "records": n}).encode()
    path.write_bytes(MAGIC + size.to_bytes(4, "little") + header.ljust(size - len(MAGIC) - 4, b" ") + recs.tobytes()
                     + END + body + len(body).to_bytes(4, "little") + END)


def test_a_format_1_recording_still_reads(tmp_path):
    p = tmp_path / "old.gacrec"
    write_format1(p, 50)
    ep = read_episode(p)
    assert ep.format == 1 and ep.complete and len(ep) == 50 and not ep.bad_crc
    np.testing.assert_array_equal(ep.records["action_cmd"], ep.records["action"])  # not recorded: the applied one
    np.testing.assert_array_equal(ep.records["tick"], np.arange(50))


@pytest.fixture(scope="module")
def recorded(recorded_sim):
    return recorded_sim


def test_the_commanded_action_leads_the_applied_one_at_a_phase_switch(recorded):
    (ep,) = list(Dataset(recorded).episodes())
    assert ep.format == 4  # this version's: action_cmd recorded, the trailer under a CRC, the joints counted
    r = ep.records
    switch = int(np.flatnonzero(np.diff(r["phase"]))[0]) + 1  # the schedule's first phase change
    jump = np.abs(r["action_cmd"][switch] - r["action_cmd"][switch - 1]).max()
    assert jump > 0.2  # the new phase's gains are commanded at once ...
    lag = np.abs(r["action_cmd"][switch] - r["action"][switch]).max()
    assert lag > 0.5 * jump  # ... and applied through the 0.1 s slew
    settled = switch + 100  # 0.8 s later: the slew has arrived
    np.testing.assert_allclose(r["action"][settled], r["action_cmd"][settled], atol=1e-3)


def test_training_labels_and_pairings(recorded):
    (ep,) = list(Dataset(recorded).episodes())
    X, Y, *_ = load_training_data([recorded], "gcev")
    np.testing.assert_array_equal(Y[0], np.clip(ep.records["action_cmd"], -1, 1))  # commanded by default
    X, Y, *_ = load_training_data([recorded], "gcev", label="applied")
    np.testing.assert_array_equal(Y[0], np.clip(ep.records["action"], -1, 1))
    X, Y, *_ = load_training_data([recorded], "gcev", pairing="next")
    np.testing.assert_array_equal(X[0], ep.records["e_G"][1:])  # observation t+1 ...
    np.testing.assert_array_equal(Y[0], np.clip(ep.records["action_cmd"][:-1], -1, 1))  # ... with action t
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "train", "--data", str(recorded), "--out", "x.pt",
                        "--pairing", "prev"], capture_output=True, text=True)
    assert r.returncode == 2 and "invalid choice" in r.stderr and "Traceback" not in r.stderr


def test_a_format_2_recording_still_reads_and_takes_a_late_mark(tmp_path):
    """Format 3 put the trailer's JSON under a CRC32; a format-2 file (no CRC in its trailer) reads as before."""
    import json as _json

    from gac_runtime.data.dataset import read_episode
    from gac_runtime.data.recorder import END, RECORD_SIZE, EpisodeRecorder

    p = tmp_path / "v2.gacrec"
    rec = EpisodeRecorder(p, {"task": "unit"})
    for i in range(5):
        r = rec.row()
        r["tick"] = i
        rec.commit()
    rec.close({"success": True})
    data = bytearray(p.read_bytes())
    hsize = int.from_bytes(data[8:12], "little")
    i = data.index(b'"format": 4')
    data[i:i + 11] = b'"format": 2'
    start = data.index(END, hsize)
    body = _json.dumps({"success": True, "records": 5}).encode()
    data = data[:start] + END + body + len(body).to_bytes(4, "little") + END  # the format-2 trailer: no CRC
    p.write_bytes(bytes(data))
    ep = read_episode(p)
    assert ep.format == 2 and ep.complete and ep.success and len(ep) == 5 and not ep.trailer_damaged
    assert list(ep.records["tick"]) == list(range(5)) and RECORD_SIZE == ep.records.dtype.itemsize
    EpisodeRecorder.amend_outcome(p, operator_mark=False)
    again = read_episode(p)
    assert again.outcome["operator_mark"] is False and again.format == 2
    assert p.read_bytes().endswith(len(_json.dumps(again.outcome).encode()).to_bytes(4, "little") + END)


def _record(path, n, dof, meta=None):
    from gac_runtime.data.recorder import EpisodeRecorder

    rec = EpisodeRecorder(path, meta or {"task": "unit", "robot": "fr3" if dof == 7 else "lrmate200id7l"}, dof=dof)
    for i in range(n):
        r = rec.row()
        r["tick"], r["q"], r["e_G"] = i, np.arange(dof) + i, np.full(6, i)
        rec.commit()
    rec.close({"success": True})


def test_format_4_counts_the_joints_a_7_joint_arm_records_7_and_a_format_3_file_reads_as_6(tmp_path):
    """Format 4: q, qdot and qdot_cmd hold the header's dof values (the FR3's 7); a 6-joint format-4 record is a
    format-3 one, so a format-3 file (no dof in its header) still reads; a format-3 header claiming 7 is refused."""
    from gac_runtime.common.errors import DatasetError
    from gac_runtime.data.recorder import RECORD_SIZE

    _record(tmp_path / "fr3.gacrec", 4, 7)
    ep = read_episode(tmp_path / "fr3.gacrec")
    assert ep.format == 4 and ep.records["q"].shape == (4, 7) and ep.records["qdot_cmd"].shape == (4, 7)
    np.testing.assert_array_equal(ep.records["q"][3], np.arange(7) + 3)
    assert ep.records.dtype.itemsize == RECORD_SIZE + 3 * 8 and not ep.bad_crc and ep.complete
    _record(tmp_path / "six.gacrec", 3, 6)
    data = bytearray((tmp_path / "six.gacrec").read_bytes())
    old = b'"format": 4, "dof": 6, '
    i = data.index(old)
    data[i:i + len(old)] = b'"format": 3,'.ljust(len(old))  # the same bytes as this format-3 file had
    (tmp_path / "v3.gacrec").write_bytes(bytes(data))
    v3 = read_episode(tmp_path / "v3.gacrec")
    assert v3.format == 3 and v3.records["q"].shape == (3, 6) and v3.complete and not v3.bad_crc
    data[i:i + len(old)] = b'"format": 3, "dof": 7, '
    (tmp_path / "bad.gacrec").write_bytes(bytes(data))
    with pytest.raises(DatasetError, match="7 joints in a format-3 recording; expected 6"):
        read_episode(tmp_path / "bad.gacrec")


def test_a_dataset_of_two_arms_is_refused_in_one_line_naming_both_files(tmp_path):
    from gac_runtime.common.errors import DatasetError

    _record(tmp_path / "a_six.gacrec", 3, 6)
    _record(tmp_path / "b_seven.gacrec", 3, 7)
    assert Dataset(tmp_path / "b_seven.gacrec").arrays(("q",), success_only=False)["q"].shape == (3, 7)
    with pytest.raises(DatasetError, match=r"b_seven.gacrec: 7 joints, .*a_six.gacrec: 6; one dataset holds one arm"):
        Dataset(tmp_path).arrays(("q", "e_G"), success_only=False)
    assert Dataset(tmp_path).arrays(("e_G",), success_only=False)["e_G"].shape == (6, 6)  # no joint field: both read
