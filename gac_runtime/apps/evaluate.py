"""`gac eval`: the transfer study. Policies trained on `default`, run on any hole pose, success counted.

Each trial is one episode of the runtime against the emulated robot in lockstep (in-process, seeded start),
with the law the policy's data was collected with and the policy's input (e_G or e_C): the paper's four
combinations GAC+GCEV, CAC+CEV, GAC+CEV, CAC+GCEV come from four checkpoints.
"""

from __future__ import annotations

import json
import time
from functools import partial
from pathlib import Path

from gac_runtime.common import resources
from gac_runtime.common.errors import IKError, UsageError
from gac_runtime.common.log import get_logger
from gac_runtime.apps.backends import run_jobs
from gac_runtime.apps.plots import episode_plot

log = get_logger(__name__)

METHOD_ORDER = ["GAC+GCEV", "CAC+CEV", "GAC+CEV", "CAC+GCEV", "GIC+GCEV", "CIC+CEV", "GIC+CEV", "CIC+GCEV"]

_cache: dict = {}


def _trial(job: dict) -> dict:
    """One episode (runs in a worker process)."""
    from gac_runtime.common import log as gac_log
    from gac_runtime.control.task import Task, load_task
    from gac_runtime.core.laws import ACTUATION
    from gac_runtime.runtime import Runtime, StopReason, load_run_config, make_robot
    from gac_runtime.runtime.config import TORQUE_PERIOD_S, torque_overrides

    if not _cache:
        gac_log.configure("error")
        _cache["ok"] = True
    task = Task(job["task_cfg"]) if job.get("task_cfg") is not None else load_task(job["task"])
    overrides = {"controller.law": job["law"], "loop.pacing": "robot", "gain_channel.enabled": False,
                 "policy.checkpoint": job["checkpoint"], "policy.input": job["input"], "link.kind": "sim",
                 "link.sim.seed": job["seed"], "link.sim.emulator.seed_stream": "test",  # never a training start
                 "episode.seed": job["seed"], "episode.seed_stream": "test"}  # nor a training hole-pose error
    if job.get("robot"):
        overrides["robot.model"] = job["robot"]
    if ACTUATION[job["law"]] == "torque":  # the torque-driven arm (a policy of GIC/CIC data), at the paper's 500 Hz
        overrides.update(torque_overrides(job.get("period_s") or TORQUE_PERIOD_S))
    elif job.get("period_s"):  # an admittance policy at its arm's controller cycle (the UR's 2 ms; default: the config's)
        overrides.update({"controller.period_s": job["period_s"], "loop.stale_ticks": int(round(0.08 / job["period_s"]))})
    if job.get("record_dir"):
        overrides.update({"record.dir": job["record_dir"], "record.auto": True})
    cfg = load_run_config(job["runtime_config"], overrides)
    out = {**{k: job[k] for k in ("method", "task", "seed")}, "robot": cfg.robot.model, "period_s": cfg.controller.period_s}
    if "angle_deg" in job:
        out["angle_deg"] = job["angle_deg"]
    try:
        rt = Runtime(cfg, make_robot(cfg, task), task)
        rt.extra_meta = {"method": job["method"], "seed": job["seed"]}
        s = rt.run()
    except IKError as e:  # a hole pose the arm cannot reach: counted as a failed trial
        return {**out, "success": False, "stop_reason": "unreachable", "message": str(e)}
    if s.stop_reason is StopReason.INTERNAL_ERROR:  # a bug, not a failed trial: it ends the study (the worker logged its traceback)
        raise RuntimeError(f"trial {job['method']} on {job['task']} seed {job['seed']}: {s.message}")
    return {**out, "success": s.success, "stop_reason": str(s.stop_reason), "message": s.message, "stall": s.stall,
            "time_to_success_s": s.time_to_success_s, "peak_force_n": s.peak_force_n, "final_depth_m": s.final_depth_m,
            "final_lateral_m": s.final_lateral_m, "ticks": s.ticks}


def _run_jobs(jobs: list[dict], workers: int, progress: bool, desc: str, backend: str, address: str | None,
              checkpoints=()) -> list[dict]:
    """The trials; each local worker is handed the driver's loaded ``checkpoints`` once, before its first trial."""
    from gac_runtime.learning.policy import preload

    return run_jobs(_trial, jobs, workers, backend=backend, address=address, progress=progress, desc=desc,
                    files=("checkpoint", "runtime_config", "task"), init=partial(preload, *checkpoints))


def evaluate(checkpoints: list[str], tasks: list[str], trials: int, workers: int = 2, seed: int = 1000,
             runtime_config: str | None = None, plot_trials: str | None = None, progress: bool = True,
             backend: str = "local", address: str | None = None, torque_period_s: float | None = None,
             robot: str | None = None, velocity_period_s: float | None = None) -> dict:
    """Every checkpoint on every task, ``trials`` seeded trials each, on the local pool or Ray (apps.backends);
    ``torque_period_s``: a torque law's period (default: the paper's 2 ms); ``velocity_period_s``: an admittance law's
    (default: the runtime config's); ``robot``: the arm model (default: the runtime config's)."""
    from gac_runtime.core.laws import ACTUATION
    from gac_runtime.learning.policy import load_checkpoint

    runtime_config = runtime_config or str(resources.config_path("runtime.yaml"))
    methods = {}
    for path in checkpoints:
        ck = load_checkpoint(path)
        if ck.method in methods:
            raise UsageError(f"two checkpoints for {ck.method}: {methods[ck.method].path} and {path}")
        methods[ck.method] = ck
    jobs = []
    folders = _task_folders(tasks)
    arm = robot or _config_robot(runtime_config)
    for m, ck in methods.items():
        torque = ACTUATION[ck.law] == "torque"
        period = _trained_period(ck, torque_period_s if torque else velocity_period_s, arm) if torque or \
            velocity_period_s is not None else None
        for t in tasks:
            for i in range(trials):
                rec = str(Path(plot_trials) / "recordings" / m.replace("+", "_") / folders[t]) if plot_trials else None
                jobs.append({"method": m, "task": t, "seed": seed + i, "law": ck.law, "input": ck.input,
                             "checkpoint": ck.path, "runtime_config": runtime_config, "record_dir": rec,
                             "period_s": period, "robot": robot})
    t0 = time.monotonic()
    details = _run_jobs(jobs, workers, progress, "eval", backend, address, tuple(methods.values()))
    results: dict = {}
    for m in sorted(methods, key=lambda k: METHOD_ORDER.index(k) if k in METHOD_ORDER else 99):
        results[m] = {t: {"trials": trials, "successes": sum(d["success"] for d in details if d["method"] == m and d["task"] == t),
                          "stalls": _stalls([d for d in details if d["method"] == m and d["task"] == t])} for t in tasks}
    details.sort(key=lambda d: (d["method"], tasks.index(d["task"]), d["seed"]))
    summary = {"results": results, "tasks": tasks, "trials_per_task": trials, "seed": seed, "wall_time_s": time.monotonic() - t0,
               "backend": backend, "robot": arm,
               "checkpoints": {m: ck.path for m, ck in methods.items()}, "details": details}
    if plot_trials:
        summary["trial_plots"] = plot_recordings(Path(plot_trials) / "recordings", Path(plot_trials))
    return summary


def _trained_period(ck, period_s: float | None, robot: str) -> float | None:
    """A torque law's period for ``ck``'s trials: the one given, else the one its demonstrations ran at (a checkpoint
    of this release keeps it; else None: the paper's 2 ms). A period or an arm other than the training's is logged."""
    trained = ck.meta.get("period_s")
    if period_s is not None and trained is not None and abs(period_s - trained) > 1e-12:
        log.warning("eval_period_differs_from_training", checkpoint=ck.path, period_s=period_s, trained_period_s=trained)
    if ck.meta.get("robot") not in (None, robot):
        log.warning("eval_arm_differs_from_training", checkpoint=ck.path, robot=robot, trained_robot=ck.meta["robot"])
    return period_s if period_s is not None else trained


def _config_robot(runtime_config: str) -> str:
    """The arm model a runtime config names."""
    from gac_runtime.runtime.config import load_run_config

    return load_run_config(runtime_config, {"link.kind": "sim"}).robot.model


def _stalls(trials: list[dict]) -> dict[str, int]:
    """Failed trials that stalled, by kind (the stall reason's words before its colon or number)."""
    out: dict[str, int] = {}
    for d in trials:
        if d.get("stall"):
            kind = d["stall"].split(":")[0].split(" (")[0]
            kind = "joint at its limit" if kind.endswith("at its limit") else "no progress far from the goal" \
                if kind.startswith("no progress") else kind
            out[kind] = out.get(kind, 0) + 1
    return out


def markdown_table(summary: dict) -> str:
    tasks = summary["tasks"]
    lines = ["| Method | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]
    stalled = []
    for m, row in summary["results"].items():
        lines.append(f"| {m} | " + " | ".join(f"{100.0 * row[t]['successes'] / row[t]['trials']:.0f}" for t in tasks) + " |")
        for t in tasks:
            for kind, n_kind in row[t].get("stalls", {}).items():
                stalled.append(f"{m} on {t}: {n_kind} stalled ({kind})")
    n = summary["trials_per_task"]
    text = "\n".join(lines) + f"\n\nSuccess rate in %, {n} trial{'s' if n != 1 else ''} per task and method."
    return text + ("\n\nStalls: " + "; ".join(stalled) + "." if stalled else "")


def _task_folders(tasks: list[str]) -> dict[str, str]:
    """A recordings folder name per task: its name, or a task file's stem (a path names no folder of its own)."""
    out: dict[str, str] = {}
    for t in tasks:
        name = Path(t).stem if t.endswith((".yaml", ".yml")) else t.replace("/", "_")
        out[t] = name if name not in out.values() else f"{name}_{len(out)}"
    return out


def plot_recordings(root: Path, out: Path) -> list[str]:
    """One PNG per recorded trial (apps.plots.episode_plot)."""
    from gac_runtime.data.dataset import Dataset

    if not root.exists():
        return []
    paths = []
    for ep in Dataset(root).episodes():
        p = out / f"{ep.meta.get('method', 'x').replace('+', '_')}_{ep.meta.get('task')}_{ep.meta.get('seed')}.png"
        paths.append(episode_plot(ep, p))
    return paths


def sweep(checkpoint: str, spec: str, trials: int, workers: int = 2, seed: int = 1000, base_task: str = "default",
          runtime_config: str | None = None, progress: bool = True, backend: str = "local", address: str | None = None,
          robot: str | None = None, torque_period_s: float | None = None) -> dict:
    """Success against hole tilt about one axis: spec 'AXIS:START:STOP:STEP' in degrees, e.g. x:-135:135:15; ``robot``:
    the arm model (default: the runtime config's)."""
    from gac_runtime.learning.policy import load_checkpoint
    from gac_runtime.control.task import load_task, tilted

    try:
        axis, a0, a1, step = spec.split(":")
        a0, a1, step = float(a0), float(a1), float(step)
        if axis not in ("x", "y", "z"):
            raise ValueError(axis)
    except ValueError:
        raise UsageError(f"--sweep: expected AXIS:START:STOP:STEP with AXIS in x, y, z (degrees), got {spec!r}") from None
    if step <= 0 or a1 < a0:
        raise UsageError(f"--sweep: need STEP > 0 and STOP >= START, got {spec!r}")
    ck = load_checkpoint(checkpoint)
    base = load_task(base_task)
    runtime_config = runtime_config or str(resources.config_path("runtime.yaml"))
    torque_period_s = _trained_period(ck, torque_period_s, robot or _config_robot(runtime_config))
    angles = [a0 + k * step for k in range(int(round((a1 - a0) / step)) + 1)]
    jobs = []
    for ang in angles:
        tcfg = tilted(base.cfg, axis, ang, name=f"{base_task}_{axis}{ang:+.0f}")
        for i in range(trials):
            jobs.append({"method": ck.method, "task": tcfg.name, "task_cfg": tcfg, "angle_deg": ang, "seed": seed + i,
                         "law": ck.law, "input": ck.input, "checkpoint": ck.path, "runtime_config": runtime_config,
                         "robot": robot, "period_s": torque_period_s})
    details = _run_jobs(jobs, workers, progress, f"sweep {axis}", backend, address, (ck,))
    by_angle = {ang: {"trials": trials, "successes": sum(d["success"] for d in details if d["angle_deg"] == ang)} for ang in angles}
    return {"method": ck.method, "axis": axis, "angles_deg": angles, "results": by_angle, "details": details}


def write(summary: dict, path: str | None) -> None:
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(summary, indent=2, default=str) + "\n")
