"""The Python API as docs/python.md shows it (issue 12): its worked example runs as written, and what it returns."""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from gac_runtime.runtime import Runtime, load_run_config, make_robot

DOC = Path(__file__).resolve().parents[1] / "docs" / "python.md"


def test_the_documented_example_runs_as_written(tmp_path):
    code = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)[0]
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=180, cwd=tmp_path,
                       env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[0].startswith("True success")  # case 1 inserts
    assert "(6,)" not in r.stdout.splitlines()[1] and ", 6)" in r.stdout.splitlines()[1]


def test_the_trajectory_is_the_run_tick_by_tick():
    cfg = load_run_config(task="default", overrides={"link.kind": "sim", "gain_channel.enabled": False})
    seen = []
    rt = Runtime(cfg, make_robot(cfg, None), keep_trajectory=True, on_tick=lambda t, st, r, q: seen.append((t, q.copy())))
    s = rt.run()
    tr = rt.trajectory
    n = len(tr["t"])
    assert s.success and n == len(seen) and n > 100
    np.testing.assert_array_equal(tr["t"], [t for t, _ in seen])
    np.testing.assert_array_equal(tr["qdot_cmd"], np.array([q for _, q in seen]))  # what was sent, as sent
    assert np.all(np.diff(tr["tick"]) == 1)
    assert tr["e_G"].shape == (n, 6) and tr["g"].shape == (n, 4, 4)
    np.testing.assert_allclose(np.abs(tr["e_G"][-1]).max(), np.abs(s.final_e_G).max(), rtol=0.05)  # the same run
    assert Runtime(cfg, make_robot(cfg, None)).trajectory is None  # only when asked


def test_every_documented_snippet_runs_without_a_deprecated_name(tmp_path):
    """docs/python.md's "library in brief" blocks (the laws on their own, a run from Python) run as written, and none
    of them imports a name deprecated in 0.2 (the warnings are errors here)."""
    brief = DOC.read_text().split("## The library in brief", 1)[1]
    for code in re.findall(r"```python\n(.*?)```", brief, re.S):
        r = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", code], capture_output=True, text=True,
                           timeout=180, cwd=tmp_path)
        assert r.returncode == 0, (code, r.stderr)


def test_the_old_module_names_still_import_and_warn():
    for name in ("geometry", "kinematics", "admittance", "gains", "dataset", "gain_client"):
        r = subprocess.run([sys.executable, "-c", f"import gac_runtime.{name}"], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0 and "DeprecationWarning" in r.stderr and f"gac_runtime.{name} is deprecated" in r.stderr, r
