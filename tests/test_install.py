"""The package outside its clone: no simulator on the control path, and a non-editable install that runs anywhere."""

import json
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

from gac_runtime.apps.procs import free_udp_port

from conftest import ENV

# the runtime's process: `import mujoco` and `import torch` fail in it, as on a cell PC with neither installed
BLOCKED = textwrap.dedent("""
    import sys
    sys.modules["mujoco"] = None
    sys.modules["torch"] = None
    from gac_runtime.cli import main
    rc = main(sys.argv[1:])
    sys.exit(rc)
""")


@pytest.mark.parametrize("numba", [True, False], ids=["with-numba", "without-numba"])
def test_gac_run_over_udp_needs_neither_mujoco_nor_torch(tmp_path, numba, emulator):
    """Nor numba: without it the laws, the limiter and the checks run their reference path, to the same end."""
    port = free_udp_port()
    emu = emulator("--mode", "lockstep", "--port", str(port), "--sessions", "1", log_level="warning")
    try:
        blocked = BLOCKED if numba else BLOCKED.replace('sys.modules["torch"] = None', 'sys.modules["torch"] = None\nsys.modules["numba"] = None')
        run = subprocess.run([sys.executable, "-c", blocked, "--log-level", "warning", "run", "--port", str(port),
                              "--pacing", "robot", "--quiet", "--no-gain-channel", "--stale-ticks", "625",
                              "--summary-json", str(tmp_path / "run.json")],
                             capture_output=True, text=True, timeout=120, env=ENV)
        assert run.returncode == 0, run.stdout + run.stderr
        assert json.loads((tmp_path / "run.json").read_text())["success"] is True
        if not numba:  # the block is real: the kernels' module saw no numba
            probe = subprocess.run([sys.executable, "-c", 'import sys; sys.modules["numba"] = None\n'
                                    'from gac_runtime.core import kernels; print(kernels.AVAILABLE)'], capture_output=True, text=True)
            assert probe.stdout.strip() == "False", probe.stderr
    finally:
        emu.wait(timeout=20)


def test_blocking_mujoco_really_breaks_the_emulator():
    """The block above is real: the same interpreter set-up cannot start the emulated robot."""
    r = subprocess.run([sys.executable, "-c", BLOCKED, "run", "--link", "sim", "--quiet", "--no-gain-channel"],
                       capture_output=True, text=True, timeout=60, env=ENV)
    assert r.returncode != 0 and "mujoco" in r.stderr


@pytest.mark.slow
@pytest.mark.long(30)
def test_a_built_wheel_carries_configs_and_runs_from_another_folder(tmp_path):
    """pip wheel (not editable) -> installed into a bare folder -> `gac run --link sim --task case1` from elsewhere."""
    root = Path(__file__).resolve().parents[1]
    src = tmp_path / "src"  # a copy: a build/ folder left in the clone could smuggle stale modules into the wheel
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for part in ("gac_runtime", "configs"):
        shutil.copytree(root / part, src / part, ignore=ignore)
    for f in ("pyproject.toml", "README.md"):
        shutil.copy(root / f, src / f)
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(wheels), str(src)],
                   check=True, capture_output=True, timeout=300, cwd=tmp_path)
    (whl,) = wheels.glob("*.whl")
    names = zipfile.ZipFile(whl).namelist()
    assert "gac_runtime/configs/runtime.yaml" in names and "gac_runtime/configs/tasks/case1.yaml" in names
    assert "gac_runtime/model/lrmate200id7l/lrmate200id7l.xml" in names
    assert "gac_runtime/apps/webtuner.html" in names  # the browser tuner's page
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(whl)],
                   check=True, capture_output=True, timeout=300)
    away = tmp_path / "elsewhere"
    away.mkdir()
    env = {**ENV, "PYTHONPATH": str(site)}  # ahead of the editable install of the clone
    probe = subprocess.run([sys.executable, "-c", "import gac_runtime, sys; print(gac_runtime.__file__)"],
                           capture_output=True, text=True, cwd=away, env=env, check=True)
    assert probe.stdout.startswith(str(site))
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "info", "run", "--link", "sim", "--task", "case1",
                        "--no-gain-channel", "--summary-json", "s.json"],
                       capture_output=True, text=True, cwd=away, env=env, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    # a fresh install compiles the kernels (numba's cache is beside the installed files): said while it runs
    assert "kernels_compiling" in r.stderr and "first run after an install" in r.stderr, r.stderr[-2000:]
    assert json.loads((away / "s.json").read_text())["success"] is True
    d = subprocess.run([sys.executable, "-m", "gac_runtime", "config", "dump", "mine"], capture_output=True, text=True,
                       cwd=away, env=env, check=True)
    assert (away / "mine" / "runtime.yaml").exists() and (away / "mine" / "tasks" / "default.yaml").exists(), d.stdout
