"""Ctrl-C (SIGINT to the terminal's process group, as a terminal sends it) on the long jobs: one line, exit 130,
no traceback from a worker process or thread, promptly; `gac train` keeps its best checkpoint so far."""

import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import ENV, gac_argv, terminal_sigint


def interrupt(args, when, timeout=30, group=True, after_exit=lambda pgid: None):
    """Start ``gac ARGS`` in a process group of its own, SIGINT the group (``group=False``: gac alone, as a parent
    process would) when ``when(stderr line)`` says so (or after 60 s), and return (returncode, stderr, seconds from the
    signal to the exit); ``after_exit(pgid)`` is called the moment gac has exited."""
    p = subprocess.Popen(gac_argv(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
                         start_new_session=True, preexec_fn=terminal_sigint)
    lines = []
    t_end = time.monotonic() + 60
    for line in p.stderr:
        lines.append(line)
        if when(line) or time.monotonic() > t_end:
            break
    (os.killpg if group else os.kill)(p.pid, signal.SIGINT)
    t0 = time.monotonic()
    try:
        _, rest = p.communicate(timeout=timeout)
        after_exit(p.pid)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        pytest.fail(f"gac {args[0]} did not end within {timeout} s of Ctrl-C: {''.join(lines)[-800:]}")
    return p.returncode, "".join(lines) + rest, time.monotonic() - t0


@pytest.mark.parametrize("after_s", [0.0, 0.3, 1.5])
def test_ctrl_c_while_a_local_pool_starts_ends_the_driver(after_s):
    """A local pool's first start waits for its fork server's preload (with a cold numba cache, a compile): Ctrl-C then
    still ends the driver in a KeyboardInterrupt (130 here), no traceback from a half-started pool, no worker left."""
    code = ("import sys; sys.path.insert(0, {tests!r}); from gac_runtime.apps.backends import run_jobs; "
            "from probe_jobs import sleeps; print('start', flush=True)\n"
            "try:\n    run_jobs(sleeps, [{{'s': 3.0}}] * 2, 2, progress=False)\n"
            "except KeyboardInterrupt:\n    print('interrupted', flush=True); sys.exit(130)\n"
            ).format(tests=os.path.dirname(__file__))
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
                         start_new_session=True, preexec_fn=terminal_sigint)
    assert p.stdout.readline() == "start\n"
    time.sleep(after_s)
    os.killpg(p.pid, signal.SIGINT)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 130 and out == "interrupted\n" and "Traceback" not in err, (p.returncode, out, err[-800:])
    # the group empties: no worker runs on (the fork server and multiprocessing's resource tracker end on the driver's
    # exit, in their own time)
    t_end = time.monotonic() + 30
    while (left := subprocess.run(["pgrep", "-a", "-g", str(p.pid)], capture_output=True, text=True).stdout.strip()) \
            and time.monotonic() < t_end:
        time.sleep(0.1)
    assert left == "", left


@pytest.mark.slow
def test_ctrl_c_on_collect_is_one_line_and_130(tmp_path):
    rc, err, dt = interrupt(["collect", "--episodes", "40", "--workers", "1", "--out", str(tmp_path / "d")],
                            lambda line: "progress" in line and "job='collect default'" in line)
    assert rc == 130 and "Traceback" not in err and err.rstrip().endswith("gac: error: interrupted"), err[-800:]
    assert dt < 10


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.slow
def test_sigint_to_collect_alone_ends_its_workers_children_before_it_exits(tmp_path):
    # a parent (a script, a scheduler) signals gac alone: the emulators, runtimes and experts are gac's to end
    alive: list[bool] = []
    rc, err, dt = interrupt(["collect", "--episodes", "40", "--workers", "1", "--out", str(tmp_path / "d")],
                            lambda line: "progress" in line and "job='collect default'" in line, group=False,
                            after_exit=lambda pgid: alive.append(_group_alive(pgid)))
    assert rc == 130 and "Traceback" not in err and err.rstrip().endswith("gac: error: interrupted"), err[-800:]
    assert alive == [False], "a worker's emulator, runtime or expert outlived gac collect"
    assert dt < 10


@pytest.mark.slow
def test_ctrl_c_on_eval_ends_its_pool_at_once(tmp_path, recorded_sim):
    ck = tmp_path / "p.pt"
    r = subprocess.run(gac_argv("--log-level", "error", "train", "--data", str(recorded_sim), "--out", str(ck),
                                "--epochs", "3"), capture_output=True, text=True, timeout=120, env=ENV)
    assert r.returncode == 0, r.stderr
    rc, err, dt = interrupt(["eval", "--policy", str(ck), "--tasks", "default,case1", "--trials", "8", "--workers", "2"],
                            lambda line: "progress" in line and "job=eval" in line)
    assert rc == 130 and "Traceback" not in err and err.rstrip().endswith("gac: error: interrupted"), err[-800:]
    assert dt < 10  # (before: the pool's workers took SIGTERM as a request and the driver waited forever)


@pytest.mark.slow
def test_ctrl_c_on_train_keeps_the_best_checkpoint_so_far(tmp_path, recorded_sim):
    ck = tmp_path / "p.pt"
    rc, err, _ = interrupt(["train", "--data", str(recorded_sim), "--out", str(ck), "--epochs", "100000",
                            "--patience", "100000"], lambda line: "progress" in line and "job='train gcev'" in line)
    assert rc == 130 and "Traceback" not in err, err[-800:]
    assert "interrupted after epoch" in err and f"{ck} holds the best so far" in err
    from gac_runtime.learning.policy import load_checkpoint

    c = load_checkpoint(ck)
    assert c.meta["interrupted"] is True and 0 <= c.meta["best_epoch"] < c.meta["epochs_run"] < 100000
