"""What a new user meets on screen (issue 25): a dry run says so and what it would have sent, the demo's gain channel
is off unless asked for, --quiet is quiet, the banner names where the gains come from."""


import pytest

from conftest import gac, start_emulator
from gac_runtime.apps.procs import free_udp_port


def sm_emulator(tmp_path):
    port = free_udp_port()
    emu = start_emulator("--protocol", "stream-motion", "--ft", "status", "--mode", "lockstep", "--port", str(port),
                         "--sessions", "1", "--summary-json", str(tmp_path / "emu.json"), log_level="warning")
    return emu, port


@pytest.mark.slow
def test_a_dry_run_says_so_and_what_it_would_have_sent(tmp_path):
    emu, port = sm_emulator(tmp_path)
    try:
        r = gac("run", "--link", "stream-motion", "--ft", "status", "--port", str(port), "--dry-run", "--no-gain-channel",
                "--quiet", "--summary-json", str(tmp_path / "run.json"), timeout=60)
    finally:
        emu.wait(timeout=20)
    lines = r.stdout.splitlines()
    assert lines[0].startswith("gac run: DRY RUN (do_motn_ctrl = 0: nothing moves)"), r.stdout
    assert any(x.startswith("DRY RUN ENDED (stuck)") for x in lines), r.stdout  # not "NOT INSERTED"
    assert "NOT INSERTED" not in r.stdout
    last = [x for x in lines if x.startswith("DRY RUN: nothing moved.")]
    assert last and "of the controller's tables" in last[0] and "within them" in last[0], r.stdout
    assert r.returncode == 0, (r.stdout, r.stderr)  # a dry run within the tables passes


def test_a_dry_run_over_a_link_that_would_move_is_refused():
    r = gac("run", "--link", "sim", "--no-gain-channel", "--dry-run", timeout=60)
    assert r.returncode == 2 and r.stdout == "", (r.stdout, r.stderr)
    assert r.stderr.strip().splitlines() == ["gac: error: --dry-run: only the stream-motion, franka and ur links have a "
                                             "dry run; link sim would move the arm"], r.stderr


@pytest.mark.slow
def test_the_demo_keeps_its_gain_channel_off_so_a_taken_port_does_not_matter():
    import socket

    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 60020))  # the shipped gain port, held by someone else
    try:
        r = gac("demo", "--mode", "lockstep", timeout=120)
    finally:
        taken.close()
    assert r.returncode == 0, (r.stdout, r.stderr)
    banner = next(x for x in r.stdout.splitlines() if x.startswith("gac run:"))
    assert banner.endswith("gains from schedule, gain channel off"), banner
    assert "RESULT: INSERTED" in r.stdout


def test_quiet_logs_only_warnings_and_errors():
    q = gac("run", "--link", "sim", "--no-gain-channel", "--quiet", timeout=120)
    assert q.returncode == 0, q.stderr
    assert "[info" not in q.stderr and q.stderr.strip() == "", q.stderr  # nothing logged below warning
    assert not any(x.startswith("t=") for x in q.stdout.splitlines())  # no progress lines
    v = gac("run", "--link", "sim", "--no-gain-channel", "--quiet", "--log-level", "info", timeout=120)
    assert "[info" in v.stderr  # an explicit level wins over --quiet


def test_no_machines_timing_in_the_code():
    """Comments and docstrings say what and why; a VM's timings live in docs/benchmarks.md and docs/results.md."""
    import ast
    import io
    import re
    import tokenize
    from pathlib import Path

    pat = re.compile(r"\b\d+(\.\d+)? ?(µs|us)\b|\bVM\b")
    found = []
    for f in sorted(Path(__file__).resolve().parents[1].joinpath("gac_runtime").rglob("*.py")):
        src = f.read_text()
        texts = [t.string for t in tokenize.generate_tokens(io.StringIO(src).readline) if t.type == tokenize.COMMENT]
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                doc = ast.get_docstring(node, clean=False)
                if doc:
                    texts.append(doc)
        found += [f"{f.name}: {m.group(0)!r} in {t.strip()[:80]!r}" for t in texts for m in [pat.search(t)] if m]
    assert not found, "\n".join(found)


@pytest.mark.slow
def test_a_protocol_mismatch_and_an_empty_port_are_named(emulator):
    """The gac link at a J519 controller is told so (a J519 capability request moves nothing); a port nobody listens on
    is told apart from a silent robot (the kernel's port-unreachable), on both links."""
    port = free_udp_port()
    emu = emulator("--protocol", "stream-motion", "--port", str(port), "--duration", "20")
    try:
        r = gac("run", "--port", str(port), "--no-gain-channel", "--quiet", "--set", "link.gac.connect_timeout_s=1",
                timeout=60)
    finally:
        emu.terminate()
        emu.wait(timeout=10)
    assert r.returncode == 3
    assert "it speaks FANUC Stream Motion (J519), not the gac protocol: use --link stream-motion" in r.stderr, r.stderr
    empty = free_udp_port()
    r = gac("run", "--port", str(empty), "--no-gain-channel", "--quiet", "--set", "link.gac.connect_timeout_s=1", timeout=60)
    assert r.returncode == 3 and "nothing listens on that port" in r.stderr, r.stderr
    r = gac("run", "--link", "stream-motion", "--ft", "status", "--port", str(empty), "--no-gain-channel", "--quiet",
            "--set", "link.stream_motion.connect_timeout_s=1", timeout=60)
    assert r.returncode == 3 and "nothing listens on that port" in r.stderr, r.stderr


def test_the_version_is_one_number_everywhere():
    """`gac --version`, the package metadata's version and the CHANGELOG's newest release say the same (issue 25: the
    command said 0.1.0 while the README spoke of 0.2)."""
    import re
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    version = tomllib.loads((root / "pyproject.toml").read_text())["project"]["version"]
    r = gac("--version", timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == f"gac_runtime {version}"
    newest = re.search(r"^## (\S+)", (root / "CHANGELOG.md").read_text(), re.M).group(1)
    assert newest == version


def test_a_start_up_step_that_runs_long_says_so_while_it_runs_and_a_quick_one_says_nothing():
    """numba compiling the kernels after an install (20-30 s of silence before anything moved): a notice while it runs."""
    import threading

    from gac_runtime.common.timing import notice_if_slow

    before = threading.active_count()
    came = threading.Event()
    with notice_if_slow(0.01, came.set):
        assert came.wait(10)  # the block outlives the threshold: the notice comes while it is still running
    said = []
    with notice_if_slow(60.0, lambda: said.append(1)):
        pass
    assert said == [] and threading.active_count() == before  # a quick block: nothing said, no timer left behind
