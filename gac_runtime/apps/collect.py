"""`gac collect`: demonstrations from the scripted expert, in parallel workers, over the real channels.

Each worker is three processes, exactly what a user would start by hand (on this machine, or as one Ray job per worker
with ``backend="ray"``: its episodes are recorded on the node that ran it and come back as files):
  gac emulator --mode lockstep --seed S           the robot (start pose of episode i drawn from (S, i))
  gac run --episodes N --record DIR --record-auto  the runtime, recording every episode
  gac expert --seed S                             the expert, answering telemetry over the gain channel
With a torque law (gic, cic) the robot is the runtime's in-process torque-driven arm (``--link sim --actuation
torque``, the same seeded starts), at the paper's 2 ms unless a period is given: two processes per worker.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import tempfile
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from gac_runtime.apps.procs import free_udp_port, gac_command
from gac_runtime.common import resources
from gac_runtime.common.errors import UsageError
from gac_runtime.core.laws import ACTUATION

from gac_runtime.runtime.config import TORQUE_PERIOD_S

TORQUE_LAWS = tuple(k for k, v in ACTUATION.items() if v == "torque")
from gac_runtime.data.dataset import episode_files, read_episode


@dataclass
class WorkerResult:
    worker: int
    episodes: int
    successes: int
    returncode: int
    stderr_tail: str
    stop_reasons: dict


def _split(n: int, w: int) -> list[int]:
    return [n // w + (1 if i < n % w else 0) for i in range(w)]


def _events_pipe() -> tuple[int, int]:
    r, w = os.pipe()
    os.set_inheritable(w, True)
    return r, w


def _json_lines(fd: int):
    """The JSON events a child writes to its end of a pipe, until it closes it."""
    with os.fdopen(fd, "r") as f:
        for line in f:
            try:
                yield json.loads(line)
            except ValueError:
                continue


def run_worker(i: int, episodes: int, task: str, out: Path, seed: int, runtime_config: str, law: str | None,
               period: float | None, on_episode, spawned=lambda p: None, robot: str | None = None) -> WorkerResult:
    """One worker: emulator, runtime and expert processes; the runtime's JSON events say how each episode ended.
    ``spawned(p)`` is told of each child process as it starts (the driver's Ctrl-C ends them); ``robot``: the arm
    model (default: the runtime config's)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    torque = law in TORQUE_LAWS
    arm = ["--robot", robot] if robot else []
    if torque:
        period = period or TORQUE_PERIOD_S
        emu, robot_args = None, ["--link", "sim", "--actuation", "torque", "--set", f"link.sim.seed={seed}", *arm]
    else:
        emu, robot_args = _start_emulator(task, seed, episodes, period, env, spawned, arm)
        robot_args += arm
    run_r, run_w = _events_pipe()
    run_args = ["--log-level", "error", "run", "--config", runtime_config, "--task", task, *robot_args,
                "--pacing", "robot", "--gain-port", "0", "--episodes", str(episodes), "--record", str(out),
                "--record-auto", "--quiet", "--wait-for-gains", "10", "--summary-json", str(out / f".worker{i}_run.json"),
                # lockstep: nothing moves while the link is quiet, so a wall-clock stall of a shared host must not
                # end an episode; 5 s instead of the realtime 80 ms
                "--stale-ticks", str(int(5.0 / (period or 0.008))), "--meta", f"seed={seed}", "--meta", f"worker={i}",
                "--set", f"episode.seed={seed}",  # a task's hole-pose errors drawn per episode from (seed, i)
                "--meta", "gains=scripted_expert", "--events", f"/dev/fd/{run_w}"]
    if law:
        run_args += ["--law", law]
    if period:
        run_args += ["--period", str(period)]
    return _run_and_expert(i, run_args, run_w, run_r, emu, seed, env, on_episode, spawned)


def _start_emulator(task: str, seed: int, episodes: int, period: float | None, env: dict, spawned, arm=()):
    """The lockstep emulator of a velocity-law worker, bound: (process, the runtime's link flags)."""
    emu_port = free_udp_port()
    emu_r, emu_w = _events_pipe()
    emu_args = ["--log-level", "error", "emulator", "--mode", "lockstep", "--task", task, "--port", str(emu_port),
                "--seed", str(seed), "--sessions", str(episodes), "--lockstep-timeout", "5", "--events", f"/dev/fd/{emu_w}",
                *arm]
    if period:
        emu_args += ["--cycle", str(period)]
    emu = subprocess.Popen(gac_command(*emu_args), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, text=True, env=env,
                           pass_fds=(emu_w,))
    spawned(emu)
    os.close(emu_w)
    next(_json_lines(emu_r), None)  # "listening": the emulator is bound
    return emu, ["--port", str(emu_port)]


def _run_and_expert(i: int, run_args: list[str], run_w: int, run_r: int, emu, seed: int, env: dict, on_episode,
                    spawned) -> WorkerResult:
    """The runtime, and the expert once the runtime's gain channel is bound; how each episode ended."""
    run = subprocess.Popen(gac_command(*run_args), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
                           pass_fds=(run_w,))
    spawned(run)
    os.close(run_w)
    events = _json_lines(run_r)
    expert = None
    done = ok = 0
    reasons: dict = {}
    for ev in events:
        if ev.get("event") == "ready" and expert is None:  # the gain channel is bound: start the expert on its port
            # the worker ends the expert with its runtime; the idle exit only reaps an expert whose collect was killed
            # (at 5 s, a loaded machine's pause between two episodes ended the expert and with it the worker's episodes)
            expert = subprocess.Popen(gac_command("--log-level", "error", "expert", "--port", str(ev["gain_port"]),
                                                  "--seed", str(seed), "--idle-exit", "60"),
                                      stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
            spawned(expert)
        elif ev.get("event") == "episode":
            done += 1
            ok += bool(ev["success"])
            reasons[ev["stop_reason"]] = reasons.get(ev["stop_reason"], 0) + 1
            on_episode(bool(ev["success"]))
    rc = run.wait()
    err = run.stderr.read()
    if expert is not None:
        expert.terminate()
    for p in (expert, emu):
        if p is None:
            continue
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
    return WorkerResult(i, done, ok, rc, err[-2000:], reasons)


def _ray_worker(job: dict) -> dict:
    """One worker as a Ray job: ``run_worker`` into a folder of the node that runs it; the recordings come back as bytes."""
    with tempfile.TemporaryDirectory(prefix="gac_collect_") as d:
        r = run_worker(job["worker"], job["episodes"], job["task"], Path(d), job["seed"], job["runtime_config"],
                       job["law"], job["period"], lambda success: None, robot=job.get("robot"))
        files = {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(Path(d).rglob("*")) if p.is_file()}
    return {"result": dataclasses.asdict(r), "files": files}


def _collect_on_ray(jobs: list[dict], out: Path, workers: int, address: str | None, progress: bool) -> list[WorkerResult]:
    from gac_runtime.apps.backends import run_jobs

    results = []
    for r in run_jobs(_ray_worker, jobs, workers, backend="ray", address=address, progress=progress, desc="collect (ray)",
                      files=("runtime_config", "task")):
        for name, data in r["files"].items():
            (out / name).parent.mkdir(parents=True, exist_ok=True)
            (out / name).write_bytes(data)
        results.append(WorkerResult(**r["result"]))
    return results


def collect(task: str, episodes: int, workers: int, out: str | Path, seed: int = 0, runtime_config: str | None = None,
            law: str | None = None, period: float | None = None, progress: bool = True, resume: bool = False,
            backend: str = "local", address: str | None = None, robot: str | None = None) -> dict:
    """``workers`` workers of (emulator, runtime, expert); worker w draws starts with seed + 1000 w (``resume``: after
    the seeds an existing dataset in ``out`` used). ``backend="ray"``: each worker a Ray job (apps.backends), the same
    workers, seeds and episodes. ``robot``: the arm model (default: the runtime config's)."""
    from gac_runtime.apps.backends import check_backend

    check_backend(backend, address)
    runtime_config = runtime_config or str(resources.config_path("runtime.yaml"))
    cfg = _config(runtime_config)
    robot = robot or cfg.robot.model  # the emulator's arm is the runtime's (a config naming the UR5e: both)
    _check_arm(robot, law or cfg.controller.law)
    from gac_runtime.common.progress import progress as progress_bar

    out = Path(out)
    existing = episode_files(out) if out.exists() else []
    if existing and not resume:
        raise UsageError(f"--out: {out} already holds {len(existing)} episodes; give a new folder, or --continue to add "
                         "episodes with new seeds")
    if existing:  # continue after the seeds already used: worker seeds stay disjoint from every earlier one
        used = [read_episode(p).meta.get("seed") for p in existing]
        seed = max([int(u) for u in used if isinstance(u, (int, float)) or str(u).lstrip("-").isdigit()] + [seed - 1000]) + 1000
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    plan = [(i, n) for i, n in enumerate(_split(episodes, workers)) if n > 0]
    if backend == "ray":
        jobs = [{"worker": i, "episodes": n, "task": task, "seed": seed + 1000 * i, "runtime_config": runtime_config,
                 "law": law, "period": period, "robot": robot} for i, n in plan]
        return _summary(task, seed, out, workers, t0, _collect_on_ray(jobs, out, workers, address, progress), backend)
    bar = progress_bar(total=episodes, desc=f"collect {task}", unit="ep", enabled=progress, file=sys.stderr)
    lock = threading.Lock()
    counts = {"ok": 0}
    stopping = threading.Event()
    children: list[subprocess.Popen] = []

    def on_episode(success: bool) -> None:
        with lock:
            if stopping.is_set():  # interrupted: nothing more on the screen after the one line
                return
            counts["ok"] += success
            bar.set_postfix(success=counts["ok"])
            bar.update(1)

    def spawned(p: subprocess.Popen) -> None:
        with lock:
            children.append(p)
        if stopping.is_set():
            _end_children([p])

    results: list[WorkerResult] = []
    threads = []
    for i, n in plan:
        th = threading.Thread(target=lambda i=i, n=n: results.append(
            run_worker(i, n, task, out, seed + 1000 * i, runtime_config, law, period, on_episode, spawned, robot)),
            daemon=True)
        th.start()
        threads.append(th)
    try:
        for th in threads:
            th.join()
    except KeyboardInterrupt:  # the terminal's Ctrl-C reached the children too; a parent's SIGINT may have reached only us
        with lock:
            stopping.set()
            mine = list(children)
        _end_children(mine)
        for th in threads:
            th.join(timeout=5.0)
        raise
    finally:
        bar.close()
    return _summary(task, seed, out, workers, t0, results, backend)


def _config(runtime_config: str):
    """The runtime config as the workers' runs read it (the in-process arm's ceilings: a table's dropped force stop)."""
    from gac_runtime.runtime.config import load_run_config

    return load_run_config(runtime_config, {"link.kind": "sim"})


def _check_arm(robot: str, law: str) -> None:
    """UsageError before any process starts: a 7-joint arm's demonstrations are a torque law's, on the in-process arm
    (a velocity law's lockstep emulator speaks a 6-joint protocol; the FCI emulator is not one collect runs)."""
    from gac_runtime.model.registry import get_robot

    if get_robot(robot).dof > 6 and law not in TORQUE_LAWS:
        raise UsageError(f"--robot {robot}: its demonstrations are collected with a torque law on the in-process arm "
                         f"(--law {' or '.join(TORQUE_LAWS)}); a velocity law ({law}) would need the FCI emulator, which "
                         "collect does not run")


def _end_children(procs: list[subprocess.Popen], grace_s: float = 5.0) -> None:
    """SIGINT to each child still running (a runtime closes its recording), SIGKILL to any still running after
    ``grace_s``."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    t_end = time.monotonic() + grace_s
    for p in procs:
        try:
            p.wait(timeout=max(0.0, t_end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _summary(task: str, seed: int, out: Path, workers: int, t0: float, results: list[WorkerResult], backend: str) -> dict:
    from gac_runtime.data.dataset import verify

    rep = verify(out)
    summary = {
        "task": task, "first_seed": seed, "episodes": rep["episodes"], "successes": rep["successes"], "incomplete": rep["incomplete"],
        "samples": rep["records"], "wall_time_s": time.monotonic() - t0, "workers": workers, "out": str(out), "backend": backend,
        "worker_returncodes": [r.returncode for r in sorted(results, key=lambda r: r.worker)],
        "runtime_episodes": sum(r.episodes for r in results),
        "runtime_stop_reasons": {k: sum(r.stop_reasons.get(k, 0) for r in results) for k in {k for r in results for k in r.stop_reasons}},
    }
    failed = [r for r in results if r.returncode not in (0, 1)]
    if failed:
        summary["worker_errors"] = {r.worker: r.stderr_tail for r in failed}
    return summary
