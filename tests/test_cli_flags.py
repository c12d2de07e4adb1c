"""Every flag is documented and typed: a bad value is one line naming the flag and what it accepts, exit 2."""

import argparse
import subprocess
import sys

import pytest

from gac_runtime.cli import COMMANDS, build_parser

from conftest import gac, gac_here


def _subparsers(p):
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sp in a.choices.items():
                yield name, sp
                yield from ((f"{name} {n}", s) for n, s in _subparsers(sp))


def test_every_flag_has_help_and_every_command_an_example():
    parser = build_parser()
    subs = dict(_subparsers(parser))
    assert {c.replace("_", "-") for c in COMMANDS} <= set(subs)
    for name, sp in subs.items():
        for a in sp._actions:
            if a.option_strings and a.dest != "help":
                assert a.help, f"gac {name} {a.option_strings[0]} has no help"
        if " " not in name and name not in ("gains", "config"):
            assert sp.epilog and "example" in sp.epilog, f"gac {name} --help shows no example"
    assert "default: 1" in subs["run"].format_help()  # defaults are shown


BAD = [
    (("run", "--port", "99999"), "--port"),
    (("run", "--port", "0"), "robot_port"),
    (("run", "--gain-port", "-1"), "--gain-port"),
    (("run", "--period", "-0.008"), "--period"),
    (("run", "--period", "0"), "--period"),
    (("run", "--stale-ticks", "-1"), "--stale-ticks"),
    (("run", "--episodes", "-1"), "--episodes"),
    (("run", "--host", "no-such-host.invalid"), "unknown host"),
    (("run", "--task", "case9"), "unknown task 'case9'"),
    (("run", "--gains", "nonsense"), "--gains"),
    (("run", "--meta", "novalue"), "--meta"),
    (("run", "--set", "loop.pacing"), "--set"),
    (("run", "--set", "loop.nosuch=1"), "unknown key"),
    (("run", "--set", "controller.inertia=[1, 2]"), "controller.inertia"),
    (("run", "--set", "loop.rehearse_s=0", "--set", "loop.rehearse_repeat=true"), "set rehearse_s > 0"),
    (("emulator", "--cycle", "0"), "--cycle"),
    (("emulator", "--protocol", "stream-motion", "--spin", "0.001"), "gac protocol"),
    (("emulator", "--watchdog-cycles", "0"), "--watchdog-cycles"),
    (("emulator", "--port", "99999"), "--port"),
    (("collect", "--out", "x", "--episodes", "-1"), "--episodes"),
    (("collect", "--out", "x", "--workers", "0"), "--workers"),
    (("collect", "--out", "x", "--task", "case9"), "unknown task"),
    (("eval", "--policy", "p.pt", "--trials", "-3"), "--trials"),
    (("eval", "--policy", "p.pt", "--tasks", "default,case9"), "unknown task 'case9'"),
    (("model", "--robot", "iiwa14"), "invalid choice: 'iiwa14' (choose from 'fr3', 'lrmate200id7l', 'ur5e')"),
    (("config", "check", "/no/such.yaml"), "cannot read"),
]


@pytest.mark.parametrize("args, words", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_a_bad_value_is_one_line_and_exit_2(args, words, tmp_path):
    r = gac_here(*args, cwd=tmp_path)  # (the console script itself: test_a_bad_value_from_the_console_script_...)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and words in lines[0], r.stderr
    assert not (tmp_path / "x").exists()  # refused before any folder or worker was made


def test_a_bad_value_from_the_console_script_is_the_same_one_line(tmp_path):
    for args, words in (BAD[0], BAD[8], BAD[-1]):  # an argparse refusal, a config one, a file one
        r = subprocess.run([sys.executable, "-m", "gac_runtime", *args], capture_output=True, text=True, timeout=60,
                           cwd=tmp_path)
        assert (r.returncode, r.stderr) == (2, gac_here(*args, cwd=tmp_path).stderr) and words in r.stderr


def test_a_set_flag_names_its_key_once():
    r = gac("run", "--set", "loop.rehearse_s=5")
    assert r.returncode == 2 and r.stderr.strip() == "gac: error: --set loop.rehearse_s: must be in [0, 0.1) s, got 5.0"


def test_global_flags_work_after_the_command_too(tmp_path):
    log = tmp_path / "log.jsonl"
    r = gac("model", "--log-level", "debug", "--log-json", str(log))
    assert r.returncode == 0, r.stderr
    r = gac("--log-level", "error", "model")
    assert r.returncode == 0, r.stderr


def test_set_and_flags_reach_the_config_and_the_flag_wins_over_the_file(tmp_path):
    from gac_runtime.cli.run import load_config

    parser = build_parser()
    args = parser.parse_args(["run", "--law", "cac", "--set", "loop.pacing=fixed_rate", "--set", "safety.max_force_n=90",
                              "--period", "0.004"])
    cfg = load_config(args)
    assert cfg.controller.law == "cac" and cfg.loop.pacing == "fixed_rate" and cfg.safety.max_force_n == 90.0
    assert cfg.controller.period_s == 0.004 and cfg.loop.stale_ticks == 20  # 80 ms kept at the shorter period


@pytest.mark.parametrize("args", [
    ("run", "--link", "sim", "--summary-json", "{f}/r.json"),
    ("run", "--link", "sim", "--events", "{f}/e.jsonl"),
    ("emulator", "--summary-json", "{f}/e.json"),
    ("eval", "--policy", "x.pt", "--summary-json", "{f}/e.json"),
    ("train", "--data", "d", "--out", "{f}/x.pt"),
    ("collect", "--out", "{f}"),
    ("run", "--link", "sim", "--summary-json", "{d}"),
    ("reproduce", "table3", "--out", "{f}/r"),
    ("dataset", "export", "{d}", "--out", "{f}/x.npz"),
    ("dataset", "export", "{d}", "--format", "lerobot", "--out", "{f}/l"),
    ("dataset", "export", "{d}", "--format", "hdf5", "--out", "{f}/x.hdf5"),
    ("dataset", "plot", "{d}/ep.gacrec", "--out", "{f}/p.png"),
    ("dataset", "render", "{d}/ep.gacrec", "--mp4", "{f}/v.mp4"),
])
def test_an_output_path_that_cannot_be_written_is_one_line_before_any_work(tmp_path, args):
    """Issue 24.12/15: an --events path under a file gave a traceback; --summary-json under a file said 'File exists'
    after the run and exited 0. Outputs are checked first: exit 2, one line naming the flag and what is wrong."""
    import time

    f = tmp_path / "afile"
    f.write_text("x")
    argv = [a.format(f=f, d=tmp_path) for a in args]
    t0 = time.monotonic()
    r = gac_here(*argv, cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    line = r.stderr.strip()
    assert len(line.splitlines()) == 1 and any(flag in line for flag in ("--summary-json", "--events", "--out", "--mp4")), line
    assert "folder" in line and time.monotonic() - t0 < 20  # refused at once, nothing run


def test_an_export_into_a_folder_not_there_yet_creates_it(tmp_path, recorded_sim):
    """`dataset export --out /new/dir/x.npz` tracebacked while the LeRobot export created its folders: every format
    (and plot) now creates the folders its output goes in."""
    for fmt, out in (("npz", "a/b/x.npz"), ("hdf5", "c/d/x.hdf5"), ("lerobot", "e/f/l")):
        r = gac("dataset", "export", str(recorded_sim), "--format", fmt, "--out", str(tmp_path / out), timeout=120)
        assert r.returncode == 0 and (tmp_path / out).exists(), (fmt, r.stderr)
    ep = next(recorded_sim.glob("*.gacrec"))
    r = gac("dataset", "plot", str(ep), "--out", str(tmp_path / "g/h/p.png"), timeout=120)
    assert r.returncode == 0 and (tmp_path / "g/h/p.png").stat().st_size > 10_000, r.stderr


def test_collect_checks_a_torque_laws_config_as_its_workers_run_it(tmp_path, monkeypatch):
    """A torque law is collected on the in-process arm, whose ceilings are a study's (a force stop up to 1e6 N, as
    `gac reproduce table1` writes): accepted there, and still refused for a velocity law over a robot link."""
    import yaml

    from gac_runtime.apps import collect as C
    from gac_runtime.common import resources

    d = yaml.safe_load(resources.config_path("runtime.yaml").read_text())
    d["safety"]["max_force_n"] = 1.0e6
    (tmp_path / "rt.yaml").write_text(yaml.safe_dump(d))
    calls = []
    monkeypatch.setattr(C, "collect", lambda *a, **k: calls.append((a, k)) or {
        "episodes": 0, "successes": 0, "incomplete": 0, "samples": 0, "wall_time_s": 0.0, "workers": 1, "out": "x"})
    common = ("collect", "--config", str(tmp_path / "rt.yaml"), "--out", str(tmp_path / "d"), "--episodes", "1")
    r = gac_here(*common, "--law", "gic")
    assert r.returncode == 0 and len(calls) == 1, r.stderr
    r = gac_here(*common, "--law", "gac")
    assert r.returncode == 2 and "safety.max_force_n" in r.stderr and "1000 N" in r.stderr and len(calls) == 1
