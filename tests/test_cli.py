"""The `gac` console script, run as a real subprocess."""

import json
import subprocess
import sys
from pathlib import Path

import yaml

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def gac(*args, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", "gac_runtime", *args], capture_output=True, text=True, timeout=timeout
    )


def test_help_lists_subcommands():
    r = gac("--help")
    assert r.returncode == 0
    for sub in ("demo", "emulator", "run", "freespace", "config", "model"):
        assert sub in r.stdout


def test_demo_converges_and_writes_summary(tmp_path):
    out = tmp_path / "summary.json"
    log = tmp_path / "log.jsonl"
    r = gac("--log-json", str(log), "freespace", "--summary-json", str(out))
    assert r.returncode == 0, r.stderr
    assert "RESULT: CONVERGED" in r.stdout
    s = json.loads(out.read_text())
    assert s["converged"] is True and s["law"] == "gac"
    assert s["task"]["err_p"] < 1e-3 and s["transformed"]["err_p"] < 1e-3
    assert s["max_gcev_difference"] < 5e-3
    events = [json.loads(line)["event"] for line in log.read_text().splitlines()]
    assert events[0] == "demo_start" and events.count("demo_run_done") == 2


def test_demo_that_cannot_converge_exits_nonzero(tmp_path):
    d = yaml.safe_load((CONFIGS / "freespace.yaml").read_text())
    d["duration_s"] = 0.1
    d["transform"] = None
    p = tmp_path / "short.yaml"
    p.write_text(yaml.safe_dump(d))
    r = gac("freespace", "--config", str(p))
    assert r.returncode == 1
    assert "NOT CONVERGED" in r.stdout


def test_bad_config_is_one_clear_line_not_a_traceback(tmp_path):
    d = yaml.safe_load((CONFIGS / "freespace.yaml").read_text())
    d["controller"]["law"] = "pid"
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(d))
    r = gac("freespace", "--config", str(p))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert f"{p}: controller.law: expected one of 'gac', 'cac', got string 'pid'" in r.stderr
    r = gac("config", "check", "--schema", "freespace", str(p))
    assert r.returncode == 2 and "controller.law" in r.stderr
    r = gac("config", "check", "--schema", "freespace", str(CONFIGS / "freespace.yaml"))
    assert r.returncode == 0 and "valid DemoConfig" in r.stdout
