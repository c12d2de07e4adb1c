"""`gac reproduce table1`: the paper's Table I as the paper ran it, beside the paper's numbers.

Table I: the torque laws GIC and CIC at 500 Hz on the torque-driven arm, the expert's demonstrations collected on
`default` only with each law, four behaviour-cloned policies (GIC+GCEV, CIC+CEV, GIC+CEV, CIC+GCEV), each evaluated on
default and the tilted cases 1-3. Every cell: our success rate with its Wilson 95 % interval, the paper's number, and
whether the paper's number lies inside our interval (or ours is higher). Markdown, JSON and a PNG in ``out``.

``scale`` shrinks a run (demonstrations and trials alike; the test suite runs tiny ones); 1.0 is the paper's size:
about 489 k samples of demonstrations per law (375 episodes here) and 100 trials per cell.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from gac_runtime.apps.collect import collect
from gac_runtime.apps.evaluate import evaluate
from gac_runtime.apps.plots import bar_chart, wilson_interval
from gac_runtime.common.errors import UsageError
from gac_runtime.common.log import get_logger

log = get_logger(__name__)

TABLE1_TASKS = ("default", "case1", "case2", "case3")
# the paper's Table I (success %, 100 trials each; GIC/CIC trained on default only)
PAPER_TABLE1 = {
    "GIC+GCEV": {"default": 100, "case1": 99, "case2": 95, "case3": 100},
    "CIC+CEV": {"default": 100, "case1": 0, "case2": 0, "case3": 1},
    "GIC+CEV": {"default": 99, "case1": 54, "case2": 49, "case3": 27},
    "CIC+GCEV": {"default": 100, "case1": 0, "case2": 0, "case3": 0},
}
FULL_EPISODES = 375  # x ~1300 samples at 2 ms: the paper's ~489 k
FULL_TRIALS = 100
POLICIES = (("gic", "gcev"), ("cic", "cev"), ("gic", "cev"), ("cic", "gcev"))
# what this set-up does differently from the paper's, written into every table (README: "Reproducing the paper")
FORCE_STOP_N = 1000.0  # the paper had no force stop; at the shipped 150 N / 200 N, GIC+GCEV lost 44 % of case2 to impacts
DIFFERENCES = (
    "Tasks: this project's default and case1-3 (holes tilted about one fixed entrance on the LR Mate's base), not yet "
    "the paper's scene placements (issue 11 item 3).",
    f"Safety: the paper had no force stop; here the runtime's force stop and the emulator's protective stop are raised "
    f"from 150 N and 200 N to {FORCE_STOP_N:g} N (runtime.yaml in this folder), so only runaways stop a trial (with the "
    f"shipped stops GIC+GCEV lost 44 % of case2 to short impacts on the hole's rim, 50 trials). A 1 m/s tool-speed guard "
    f"ends runaway trials.",
    "Arm: the MJCF's LR Mate 200iD/7L with motors, the MJCF's armature and assumed joint friction and torque limits "
    "(TorqueDriveConfig), MuJoCo's default soft contact at a 1 ms physics step; the paper used its own LR Mate model "
    "at a 2 ms step.",
    "Demonstrations: this project's scripted expert (docs/expert.md) over the gain channel, labels its commanded "
    "action paired with the same tick; training with early stopping (patience 15) instead of 40 fixed epochs.",
)


def _size(scale: float) -> tuple[int, int]:
    if not 0 < scale <= 1:
        raise UsageError(f"--scale: expected a number in (0, 1], got {scale}")
    return max(4, round(FULL_EPISODES * scale)), max(2, round(FULL_TRIALS * scale))


def table1(out: str | Path, scale: float = 1.0, workers: int = 2, seed: int = 0, progress: bool = True,
           backend: str = "local", address: str | None = None) -> dict:
    """Collect, train and evaluate Table I into ``out``; a folder's existing datasets and checkpoints are reused."""
    from gac_runtime.data.dataset import episode_files
    from gac_runtime.learning.train import TrainConfig, train

    episodes, trials = _size(scale)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runtime_config = str(_runtime_config(out))
    t0 = time.monotonic()
    stages: dict = {}
    for law in ("gic", "cic"):
        data = out / f"data_{law}"
        have = len(episode_files(data)) if data.exists() else 0
        if have < episodes:
            s = collect("default", episodes - have, workers, data, seed, runtime_config, law=law, progress=progress,
                        resume=have > 0, backend=backend, address=address)
            stages[f"collect_{law}"] = {k: s[k] for k in ("episodes", "successes", "samples", "wall_time_s")}
    checkpoints = []
    for law, inp in POLICIES:
        ck = out / f"{law}_{inp}.pt"
        if not ck.exists():
            s = train([out / f"data_{law}"], ck, TrainConfig(input=inp, seed=seed), progress=progress)
            stages[f"train_{law}_{inp}"] = {k: s.get(k) for k in ("samples", "epochs", "best_val_loss", "wall_time_s")}
        checkpoints.append(str(ck))
    ev = evaluate(checkpoints, list(TABLE1_TASKS), trials, workers, seed=1000, runtime_config=runtime_config,
                  progress=progress, backend=backend, address=address)
    summary = {"table": "I", "scale": scale, "episodes_per_law": episodes, "trials_per_task": trials,
               "results": ev["results"], "tasks": list(TABLE1_TASKS), "paper": PAPER_TABLE1, "cells": _cells(ev["results"]),
               "differences": list(DIFFERENCES), "stages": stages, "wall_time_s": time.monotonic() - t0,
               "eval_wall_time_s": ev["wall_time_s"], "details": ev["details"]}
    _write(summary, out)
    return summary


def _runtime_config(out: Path) -> Path:
    """The shipped runtime config with the force stops raised (the paper had none), written where the table is."""
    import yaml

    from gac_runtime.common import resources

    d = yaml.safe_load(resources.config_path("runtime.yaml").read_text())
    d.setdefault("safety", {})["max_force_n"] = FORCE_STOP_N
    d["link"].setdefault("sim", {}).setdefault("emulator", {})["force_limit_n"] = FORCE_STOP_N
    path = out / "runtime.yaml"
    path.write_text("# gac reproduce table1: the shipped runtime.yaml, force stops raised (the paper had none)\n"
                    + yaml.safe_dump(d, sort_keys=False))
    return path


def _cells(results: dict) -> dict:
    """Per method and task: ours (k/n, %, Wilson 95 %), the paper's %, and whether the paper's lies in ours or below."""
    cells: dict = {}
    for m, row in results.items():
        for t, r in row.items():
            k, n = r["successes"], r["trials"]
            lo, hi = wilson_interval(k, n)
            paper = PAPER_TABLE1.get(m, {}).get(t)
            cells.setdefault(m, {})[t] = {
                "successes": k, "trials": n, "percent": 100.0 * k / n, "wilson95": [100.0 * lo, 100.0 * hi], "paper": paper,
                # the paper's lies in ours, or below it (ours higher); 1e-9: at k = n the bound is 1 - 1e-16
                "paper_in_interval_or_ours_higher": None if paper is None else bool(paper <= 100.0 * hi + 1e-9)}
    return cells


def markdown(summary: dict) -> str:
    tasks = summary["tasks"]
    lines = [f"Table I as the paper ran it (scale {summary['scale']:g}: {summary['episodes_per_law']} demonstrations per "
             f"law on default, {summary['trials_per_task']} trials per cell). Each cell: ours % [Wilson 95 %] / paper %.",
             "", "| Method | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]
    for m, row in summary["cells"].items():
        cells = []
        for t in tasks:
            c = row[t]
            mark = "" if c["paper_in_interval_or_ours_higher"] in (None, True) else " ✗"
            cells.append(f"{c['percent']:.0f} [{c['wilson95'][0]:.0f}–{c['wilson95'][1]:.0f}] / "
                         f"{'—' if c['paper'] is None else c['paper']}{mark}")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    lines += ["", "✗: the paper's number lies above our interval.", "", "Differences from the paper's set-up:"]
    lines += [f"- {d}" for d in summary["differences"]]
    return "\n".join(lines) + "\n"


def _write(summary: dict, out: Path) -> None:
    (out / "table1.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    (out / "table1.md").write_text(markdown(summary))
    bar_chart({"results": summary["results"], "tasks": summary["tasks"], "trials_per_task": summary["trials_per_task"]},
              out / "table1.png", title=f"Table I reproduced ({summary['trials_per_task']} trials per cell; x: the paper's)",
              reference=PAPER_TABLE1)
    log.info("table_written", table="I", out=str(out))
