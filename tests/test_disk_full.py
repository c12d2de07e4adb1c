"""A recording that cannot be written (issue 24, item 6): on a full disk episode 1 stopped recording, episode 2 ran on
and left a 0-byte file, and `gac run` exited 0 with one log line. Now the run stops after the episode's safe stop,
exits 3 and says so on screen; no empty file is left."""

import json
import os
import subprocess
import sys

import pytest

from conftest import ENV


@pytest.fixture
def full_disk(tmp_path):
    """A 96 KiB tmpfs: room for the header and about a second of records (root only; CI and these machines are)."""
    d = tmp_path / "small"
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(d)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here ({r.stderr.strip()}): run as root")
    yield d
    subprocess.run(["umount", str(d)], check=False)


def test_a_full_disk_stops_the_run_after_the_episode_and_says_so(tmp_path, full_disk):
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "error", "run", "--link", "sim", "--episodes", "3",
                        "--record", str(full_disk), "--record-auto", "--no-gain-channel",
                        "--summary-json", str(tmp_path / "run.json")], capture_output=True, text=True, timeout=180, env=ENV)
    assert r.returncode == 3 and "Traceback" not in r.stderr, r.stderr[-800:]
    assert "recording stopped" in r.stderr and "the run stopped after that episode (1 of 3 run)" in r.stderr, r.stderr
    s = json.loads((tmp_path / "run.json").read_text())
    assert s["recording_error"] and "episodes" not in s  # one episode, not three
    files = list(full_disk.iterdir())
    assert files and all(os.path.getsize(f) > 0 for f in files), [(f.name, os.path.getsize(f)) for f in files]
