"""`gac dataset render` (issue 12): a recorded episode replayed through the MuJoCo scene offscreen: a PNG strip and
an MP4, the picture not blank, the video one frame per 40 ms of the episode."""

import subprocess
import sys

import numpy as np
import pytest

from gac_runtime.data.dataset import Dataset

imageio = pytest.importorskip("imageio.v2")


@pytest.mark.slow
def test_an_episode_renders_to_a_strip_and_a_video(recorded_sim, tmp_path):
    (ep,) = list(Dataset(recorded_sim).episodes())
    png, mp4 = tmp_path / "s.png", tmp_path / "s.mp4"
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "dataset", "render", str(ep.path), "--out", str(png), "--mp4",
                        str(mp4), "--frames", "4"], capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    assert "4 frames" in r.stdout
    img = imageio.imread(png)
    assert img.shape[1] >= 4 * 480 and img.shape[0] >= 360
    assert img[..., :3].std() > 20  # a scene, not a blank frame
    reader = imageio.get_reader(mp4)
    n = sum(1 for _ in reader)
    assert abs(n - len(ep) / 5) <= 2  # 8 ms ticks at 25 fps: every 5th
    frames = [f for i, f in enumerate(imageio.get_reader(mp4)) if i in (0, n - 1)]
    assert np.abs(frames[0].astype(int) - frames[1].astype(int)).mean() > 1.0  # the arm moved between first and last
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "dataset", "render", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2 and "not an episode file" in r.stderr and "Traceback" not in r.stderr
