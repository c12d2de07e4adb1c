"""The `gac` console script, run as a real subprocess."""

import json
from pathlib import Path

import numpy as np
import yaml

from conftest import gac, gac_here

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def test_help_lists_subcommands():
    r = gac("--help")
    assert r.returncode == 0
    for sub in ("demo", "emulator", "run", "freespace", "config", "model"):
        assert sub in r.stdout


def test_a_command_imports_only_what_it_needs(tmp_path):
    """The parser imports the named command's module only: `gac config dump` and `gac dataset info` load neither numba
    nor MuJoCo nor torch; `gac --help` still lists every command."""
    import subprocess
    import sys

    from conftest import ENV

    probe = ("import sys; from gac_runtime.cli import main; rc = main(sys.argv[1:]); "
             "print('loaded:', sorted(m for m in ('numba', 'mujoco', 'torch') if m in sys.modules)); sys.exit(rc)")
    for args in (["config", "dump", str(tmp_path / "cfg")], ["dataset", "info", str(tmp_path / "cfg")]):
        r = subprocess.run([sys.executable, "-c", probe, *args], capture_output=True, text=True, timeout=60, env=ENV)
        assert "loaded: []" in r.stdout and "Traceback" not in r.stderr, (args, r.stdout, r.stderr)
    r = gac_here("--help")
    assert r.returncode == 0 and all(name in r.stdout for name in ("run", "emulator", "dataset", "ft-calibrate"))


def test_demo_converges_and_writes_summary(tmp_path):
    out = tmp_path / "summary.json"
    log = tmp_path / "log.jsonl"
    r = gac("--log-json", str(log), "freespace", "--summary-json", str(out))
    assert r.returncode == 0, r.stderr
    assert "RESULT: PASS (converged, left-invariant)" in r.stdout and "within the tolerance 0.001" in r.stdout
    s = json.loads(out.read_text())
    assert s["converged"] is True and s["law"] == "gac"
    assert s["task"]["err_p"] < 1e-3 and s["transformed"]["err_p"] < 1e-3
    assert s["max_gcev_difference"] < 1e-3 and s["invariant"] is True and s["passed"] is True
    # a verdict against a threshold (issue 12): the same run judged at 1e-5 fails on invariance alone
    r = gac("freespace", "--set", "invariance_tolerance=1e-5")
    assert r.returncode == 1 and "RESULT: FAIL (not left-invariant)" in r.stdout and "OVER the tolerance 1e-05" in r.stdout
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
    assert "NOT converged" in r.stdout and "RESULT: FAIL (not converged)" in r.stdout


def test_bad_config_is_one_clear_line_not_a_traceback(tmp_path):
    d = yaml.safe_load((CONFIGS / "freespace.yaml").read_text())
    d["controller"]["law"] = "pid"
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(d))
    r = gac("freespace", "--config", str(p))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert f"{p}: controller.law: expected one of 'gac', 'cac', 'gic', 'cic', got string 'pid'" in r.stderr
    r = gac("config", "check", "--schema", "freespace", str(p))
    assert r.returncode == 2 and "controller.law" in r.stderr
    r = gac("config", "check", "--schema", "freespace", str(CONFIGS / "freespace.yaml"))
    assert r.returncode == 0 and "valid DemoConfig" in r.stdout


def test_config_check_detects_the_schema_of_every_shipped_file(tmp_path):
    """Issue 12: `gac config check` on a task file assumed the run schema."""
    for f, name in [("runtime.yaml", "run"), ("tasks/default.yaml", "task"), ("emulator.yaml", "emulator"),
                    ("teleop.yaml", "teleop"), ("freespace.yaml", "freespace")]:
        r = gac_here("config", "check", str(CONFIGS / f))
        assert r.returncode == 0 and f"({name}, detected)" in r.stdout, (f, r.stdout, r.stderr)
    bad = tmp_path / "bad.yaml"
    bad.write_text("foo: 1\n")
    r = gac_here("config", "check", str(bad))
    assert r.returncode == 2 and "fit no schema; give --schema" in r.stderr and "Traceback" not in r.stderr
    r = gac_here("config", "check", str(CONFIGS / "tasks" / "default.yaml"), "--schema", "run")  # told: checked as told
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_the_experts_rules_switch_at_their_thresholds():
    """Issue 11 item 6: each rule of the scripted expert, just inside and just outside its threshold."""
    from gac_runtime.apps.expert import ExpertConfig, ScriptedExpert

    c, ex = ExpertConfig(), ScriptedExpert()

    def rule(ex_, ey, ez, angle=0.0):
        e = np.array([ex_, ey, ez, 2.0 * np.sin(angle), 0.0, 0.0])  # |e_R| = 2 sin(angle) about one axis
        ex.clean_action(e)
        return ex.rule

    assert rule(0.0, 0.0, -(c.far_m + 1e-3)) == "far" and rule(0.0, 0.0, -(c.far_m - 1e-3)) == "else"
    lo, hi = c.approach_band_m
    assert rule(0, 0, -(lo + 1e-4)) == "approach" and rule(0, 0, -(hi - 1e-4)) == "approach"
    assert rule(0, 0, -(hi + 1e-4)) == "else"
    assert rule(0, 0, -(c.near_m - 1e-4)) == "insert"  # on the axis, aligned
    assert rule(c.align_lateral_m * 0.99, 0, -0.05) == "insert" and rule(c.align_lateral_m * 1.01, 0, -0.05) == "align"
    th_in = np.arccos(1 - c.align_trace / 2 * 0.99)  # tr(I - R_d^T R) = 2 (1 - cos th) just below align_trace
    th_out = np.arccos(1 - c.align_trace / 2 * 1.01)
    assert rule(0, 0, -0.05, th_in) == "insert" and rule(0, 0, -0.05, th_out) == "align"
    np.testing.assert_array_equal(ex.clean_action(np.array([0, 0, -0.05, 0, 0, 0.0])), c.insert_action)
    noisy = [ScriptedExpert(seed=s).action(np.array([0, 0, -0.2, 0, 0, 0.0])) for s in range(400)]
    dev = np.array(noisy) - np.array(c.approach_action)
    assert abs(dev.std() - c.noise_std) < 0.01 and np.abs(np.array(noisy)).max() <= c.noise_clip  # N(0, 0.05^2), clipped


def test_a_bug_outside_the_tick_is_its_traceback_one_line_and_exit_4(monkeypatch):
    """An exception that is not a GacError is a bug: its traceback for the report, a line naming it, exit 4 (1 says a
    task was not done, which a caller such as `gac collect` takes as a normal outcome)."""
    import gac_runtime.cli.config as config_cmd

    def broken(args):
        raise KeyError("link")

    monkeypatch.setattr(config_cmd, "run", broken)
    r = gac_here("config", "dump", "/tmp/never-written")  # (the logging set-up put back after: main configures it)
    assert r.returncode == 4
    err = r.stderr
    assert "Traceback" in err and "KeyError: 'link'" in err
    assert err.rstrip().splitlines()[-1].startswith("gac: error: internal error (KeyError: 'link'): a bug in gac_runtime")


def test_freespace_takes_the_arm_by_name(tmp_path):
    """`gac freespace --robot fr3`: Lemma 1 on the 7-joint arm from the command line (GAC left-invariant, CAC not)."""
    r = gac_here("freespace", "--robot", "fr3", "--summary-json", str(tmp_path / "gac.json"))
    assert r.returncode == 0 and "GAC on fr3 in MuJoCo" in r.stdout and "RESULT: PASS (converged, left-invariant)" in r.stdout
    r = gac_here("freespace", "--robot", "fr3", "--law", "cac")
    assert r.returncode == 1 and "RESULT: FAIL (not left-invariant)" in r.stdout
    r = gac_here("freespace", "--robot", "ur5")
    assert r.returncode == 2 and "--robot" in r.stderr and "fr3" in r.stderr
