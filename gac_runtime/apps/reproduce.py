"""`gac reproduce table1|table3|fr3|ur5e`: the paper's tables as the paper ran them, beside the paper's numbers.

Table I: the torque laws GIC and CIC at 500 Hz on the torque-driven arm, the expert's demonstrations collected on the
paper's training set-up (`paper_train`) only with each law, four behaviour-cloned policies (GIC+GCEV, CIC+CEV, GIC+CEV,
CIC+GCEV), each evaluated on the paper's default and cases 1-3 (`paper_default`, `paper_case1..3`: its hole placements,
test starts and time limits). Table III: the hardware protocol in the emulator: admittance (GAC) at the controller's
8 ms cycle, 0.05 mm clearance, 75 demonstrations on `paper_hw_default`, GAC+GCEV evaluated 10 times on the default
hole, +30 deg about x and -22.5 deg about y, 60 s each. FR3: Table I's protocol on the Franka FR3, torque-driven at
1 kHz (the claim tested on a second, redundant arm; the paper has no such table, so no cell has a paper's number).
UR5e: the admittance transfer study (GAC/CAC with GCEV/CEV policies trained on `default`, tested on `default` and
`case1..3`) on the UR5e at its controller's 2 ms (a third arm; no paper's numbers either).

Every cell: our success rate with its Wilson 95 % interval, the paper's number, and whether the paper's number lies
inside our interval (or ours is higher). Markdown, JSON and a PNG in ``out``. ``scale`` shrinks a run (demonstrations
and trials alike; the test suite runs tiny ones); 1.0 is the paper's size. ``hole_error_m``: every task's hole is
where the controller is told within +-hole_error_m in x and y (a calibration error drawn per episode).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace
from pathlib import Path

from gac_runtime.apps.collect import collect
from gac_runtime.apps.evaluate import evaluate
from gac_runtime.apps.plots import bar_chart, fisher_one_sided, wilson_interval
from gac_runtime.common.errors import UsageError
from gac_runtime.common.log import get_logger
from gac_runtime.core.laws import ACTUATION
from gac_runtime.runtime.config import TORQUE_PERIOD_S

log = get_logger(__name__)

# the runtime's workspace stop, widened: paper_case3's goal is 0.91 m out, paper_tilt's +-135 deg goals 0.97 m up (the
# shipped box ends at x 0.90, z 0.90)
PAPER_WORKSPACE = ((0.15, -0.6, 0.02), (1.10, 0.6, 1.05))
# the paper had no force stop: "dropped" here means a limit no contact reaches (with the paper's armature and the
# stiffer contact, impacts on the rim passed 1000 N in 18 % of the expert's demonstrations)
FORCE_STOP_N = 1.0e6
_COMMON = (
    "Demonstrations: this project's scripted expert (docs/expert.md) over the gain channel, labels its commanded "
    "action paired with the same tick; training with early stopping (patience 15) instead of 40 fixed epochs.",
)


@dataclass(frozen=True)
class TableSpec:
    """What one of the paper's tables runs: where demonstrations come from, which policies, where they are tested."""

    name: str  # "I", "III"
    train_task: str
    tasks: tuple[str, ...]  # evaluated on these (shipped task names)
    policies: tuple[tuple[str, str], ...]  # (law, input)
    full_episodes: int  # demonstrations per law at scale 1
    full_trials: int  # trials per cell at scale 1
    paper: dict  # method -> task -> success %
    force_stop_n: float | None  # raised stops (the paper had none), or None: the shipped ones
    differences: tuple[str, ...]
    workspace: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None  # None: the shipped box
    title: str | None = None  # None: "Table NAME as the paper ran it"
    robot: str | None = None  # the arm model (robot.model); None: the shipped config's
    torque_period_s: float = TORQUE_PERIOD_S  # the torque laws' control period and the arm's cycle
    velocity_period_s: float | None = None  # the velocity laws' (the arm's controller cycle); None: the config's (J519)


TABLE1 = TableSpec(
    name="I", train_task="paper_train", tasks=("paper_default", "paper_case1", "paper_case2", "paper_case3"),
    policies=(("gic", "gcev"), ("cic", "cev"), ("gic", "cev"), ("cic", "gcev")),
    full_episodes=375,  # x ~1300 samples at 2 ms: the paper's ~489 k
    full_trials=100,
    paper={  # the paper's Table I (success %, 100 trials each; trained on default only)
        "GIC+GCEV": {"paper_default": 100, "paper_case1": 99, "paper_case2": 95, "paper_case3": 100},
        "CIC+CEV": {"paper_default": 100, "paper_case1": 0, "paper_case2": 0, "paper_case3": 1},
        "GIC+CEV": {"paper_default": 99, "paper_case1": 54, "paper_case2": 49, "paper_case3": 27},
        "CIC+GCEV": {"paper_default": 100, "paper_case1": 0, "paper_case2": 0, "paper_case3": 0},
    },
    force_stop_n=FORCE_STOP_N,
    workspace=PAPER_WORKSPACE,
    differences=(
        "Tasks: the paper's hole placements (its scene files, in this base frame, which is its world frame), each moved "
        "0.141 m out along the hole's axis: the paper's tool point is 0.240 m beyond the flange, this model's 0.099 m, "
        "so the arm reaches each goal with the paper's J1-J5; its test starts (+-4 cm, +-12 deg) and time limits (10 s, "
        "12 s for case 3), no stuck check in tests; training on its +-5 cm / +-15 deg starts with 15 s and its stuck "
        "rule (5 mm/s for 3 s).",
        f"Safety: the paper had no force stop; here the runtime's force stop and the emulator's protective stop are "
        f"dropped ({FORCE_STOP_N:g} N instead of 150 N and 200 N; runtime.yaml in this folder). A 1 m/s tool-speed "
        f"guard ends runaway trials; the workspace stop's box is widened to reach the paper's holes (case 3's goal lies "
        f"0.91 m out).",
        "Arm: the MJCF's LR Mate 200iD/7L with motors, the paper code's armature and joint damping, assumed torque and "
        "torque-rate limits (its TorqueDrive, model/lrmate200id7l), at the physics step of the tasks' contact (below); the paper used its "
        "own LR Mate model at a 2 ms step.",
    ) + _COMMON,
)

TABLE3 = TableSpec(
    name="III", train_task="paper_hw_default", tasks=("paper_hw_default", "paper_hw_case1", "paper_hw_case2"),
    policies=(("gac", "gcev"),), full_episodes=75, full_trials=10,
    paper={"GAC+GCEV": {"paper_hw_default": 100, "paper_hw_case1": 100, "paper_hw_case2": 100}},
    force_stop_n=None,
    differences=(
        "Robot: the emulated LR Mate's velocity servo at the J519 controller's 8 ms cycle (the paper: a real LR Mate "
        "200iD/7L over its streaming interface), admittance GAC with the shipped gains, M and limits.",
        "Safety: the shipped force stops stay on (runtime 150 N, the emulated controller's 200 N), as on a real cell.",
        "Hole: where the paper's hardware hole stood is not published; the admittance study's place (0.55, 0, 0.30) m "
        "is used, 0.05 mm clearance per side, 60 s per trial, no stuck check.",
    ) + _COMMON,
)
# Table I's protocol on a second, redundant arm (issue 26 item 6; the paper has no such table): the paper's holes, its
# training set-up and test starts, the four policies, the FR3 torque-driven at 1 kHz as over FCI
TABLE_FR3 = replace(
    TABLE1, name="FR3", paper={}, robot="fr3", torque_period_s=0.001,
    title="Table I's protocol on the Franka FR3 (the paper has no such table)",
    differences=(
        "Arm: the Franka FR3 (7 joints, Franka's published limits; model/fr3) instead of the LR Mate, torque-driven "
        "at 1 kHz as over FCI, the robot compensating gravity; the in-process arm (no network latency). The redundant "
        "joint is held by the laws' null-space posture term. The policies are cloned from the same scripted expert's "
        "demonstrations on the FR3.",
        "Tasks: Table I's (the paper's hole placements, test starts and time limits, in the same base frame: the FR3 "
        "stands where the LR Mate stood).",
    ) + TABLE1.differences[1:2] + _COMMON,
)
# the admittance transfer study on a third arm (issue 28 item 5; the paper has no such table): the four admittance
# policies trained on the default hole, tested on it and on the three tilted ones, the UR5e at its controller's 2 ms
TABLE_UR5E = TableSpec(
    name="UR5e", train_task="default", tasks=("default", "case1", "case2", "case3"),
    policies=(("gac", "gcev"), ("cac", "cev"), ("gac", "cev"), ("cac", "gcev")), full_episodes=300, full_trials=50,
    paper={}, force_stop_n=None, robot="ur5e", velocity_period_s=0.002,
    title="The admittance transfer study on the UR5e (the paper has no such table)",
    differences=(
        "Arm: the Universal Robots UR5e (UR's DH and limits, Menagerie's inertias; model/ur5e) instead of the LR Mate, "
        "admittance at its controller's 2 ms cycle as through speedJ over RTDE; the in-process arm (no network "
        "latency). The policies are cloned from the same scripted expert's demonstrations on the UR5e.",
        "Tasks: the admittance study's (docs/results.md, \"Policies trained on default only\"): the default hole and "
        "cases 1-3 (+30 deg about x, -30 deg about y, -90 deg about y), in the same base frame.",
        "Safety: the shipped force stops stay on (runtime 150 N, the emulated controller's 200 N), as on a real cell.",
    ) + _COMMON,
)
TABLES = {"table1": TABLE1, "table3": TABLE3, "fr3": TABLE_FR3, "ur5e": TABLE_UR5E}


def _hole_note(task: str) -> str:
    """The set-up line for a table's hole block, read from its task file."""
    from gac_runtime.control.task import load_task

    g = load_task(task).hole_geometry
    if g.block_side >= 0.5:
        return (f"Hole ({task} and its tests): four walls and a bottom plate cut in a {g.block_side:g} m square plate, "
                "as the paper's scene (a peg that misses the hole lands on the plate).")
    return (f"Hole ({task} and its tests): four walls {g.wall * 1e3:g} mm thick and a bottom plate, a {g.block_side * 1e3:g} "
            "mm block without the paper's 0.8 m plate around the hole.")


def _contact_note(task: str) -> str:
    """The set-up line for a table's contact, read from its task file (so it says what ran)."""
    from gac_runtime.control.task import load_task

    hole = load_task(task).cfg.hole
    c, m = hole.contact, hole.mount
    step = f", at a {c.physics_step_s * 1e3:g} ms physics step" if c.physics_step_s else ""
    gives = ", ".join(f"{k / 1e3:g} N/mm along {a}" for a, k in zip("xyz", m.stiffness_n_m) if k > 0)
    mount = f" and a hole fixture that gives {gives} of the hole frame ({m.mass_kg:g} kg)" if m.compliant else " on a rigid fixture"
    return (f"Contact ({task} and its tests): a stiffer MuJoCo contact than MuJoCo's default (solref {c.solref[0] * 1e3:g} "
            f"ms, solimp {c.solimp[0]:g}-{c.solimp[1]:g}{step}){mount}: the peg sinks at most a few hundredths of a mm "
            f"into a wall (docs/contact.md); the paper used MuJoCo's default and a rigid hole.")


def _size(spec: TableSpec, scale: float) -> tuple[int, int]:
    if not 0 < scale <= 1:
        raise UsageError(f"--scale: expected a number in (0, 1], got {scale}")
    return max(4, round(spec.full_episodes * scale)), max(2, round(spec.full_trials * scale))


def reproduce(table: str, out: str | Path, scale: float = 1.0, workers: int = 2, seed: int = 0, progress: bool = True,
              backend: str = "local", address: str | None = None, hole_error_m: float = 0.0,
              max_epochs: int | None = None, tasks: tuple[str, ...] | None = None) -> dict:
    """Collect, train and evaluate one table into ``out``; a folder's existing datasets and checkpoints are reused.
    ``tasks``: evaluate on these of the table's tasks only (None: all)."""
    spec = TABLES[table]
    if tasks is not None:
        unknown = [t for t in tasks if t not in spec.tasks]
        if unknown or not tasks:
            raise UsageError(f"--tasks: {', '.join(unknown) or 'none given'}; table {table}'s tasks are "
                             f"{', '.join(spec.tasks)}")
        spec = replace(spec, tasks=tuple(t for t in spec.tasks if t in tasks))
    episodes, trials = _size(spec, scale)
    _check_hole_error(hole_error_m)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runtime_config = str(_runtime_config(out, spec))
    tasks = {t: _task_file(out, t, hole_error_m) for t in (spec.train_task, *spec.tasks)}
    t0 = time.monotonic()
    stages: dict = {}
    jobs = dict(workers=workers, runtime_config=runtime_config, progress=progress, backend=backend, address=address)
    for law in sorted({law for law, _ in spec.policies}):
        _collect_into(out / f"data_{law}", tasks[spec.train_task], episodes, seed, law, stages, f"collect_{law}",
                      period=spec.torque_period_s if ACTUATION[law] == "torque" else spec.velocity_period_s, **jobs)
    checkpoints = []
    for law, inp in spec.policies:
        ck = out / f"{law}_{inp}.pt"
        stages[f"train_{law}_{inp}"] = _train_once(ck, [out / f"data_{law}"], _train_cfg(inp, seed, max_epochs), progress)
        checkpoints.append(str(ck))
    ev = evaluate(checkpoints, [tasks[t] for t in spec.tasks], trials, workers, seed=1000, runtime_config=runtime_config,
                  progress=progress, backend=backend, address=address, torque_period_s=spec.torque_period_s,
                  velocity_period_s=spec.velocity_period_s)
    by_file = {tasks[t]: t for t in spec.tasks}
    results = {m: {by_file[f]: r for f, r in row.items()} for m, row in ev["results"].items()}
    for d in ev["details"]:
        d["task"] = by_file.get(d["task"], d["task"])
    differences = list(spec.differences) + [_hole_note(spec.train_task), _contact_note(spec.train_task)] + _epochs_note(max_epochs)
    differences.append(f"Calibration: every hole lies within +-{hole_error_m * 1e3:g} mm (x, y, hole frame) of where the "
                       f"controller is told, drawn per episode." if hole_error_m else
                       "Calibration: the controller is told the exact hole pose (no hole-pose error).")
    summary = {"table": spec.name, "title": spec.title, "robot": spec.robot, "torque_period_s": spec.torque_period_s,
               "velocity_period_s": spec.velocity_period_s,
               "scale": scale, "episodes_per_law": episodes, "trials_per_task": trials,
               "transfer_test": _transfer_test(results, spec.tasks),
               "hole_error_m": hole_error_m, "train_task": spec.train_task, "results": results, "tasks": list(spec.tasks),
               "paper": spec.paper, "cells": _cells(results, spec.paper), "differences": differences, "stages": stages,
               "wall_time_s": time.monotonic() - t0, "eval_wall_time_s": ev["wall_time_s"], "details": ev["details"]}
    _write(summary, out, table)
    return summary


# Table II: the sample-efficiency study (Sec. V-C): GIC+GCEV trained on the default hole only against GIC+CEV trained
# on holes tilted about x by phi ~ U(-90, 90) deg, both tested on tilts drawn in (|phi| <= 90) and out of (90 < |phi|
# <= 135) that range
PAPER_TABLE2 = {"GIC+GCEV": {"in_distribution": 99, "out_of_distribution": 96},
                "GIC+CEV": {"in_distribution": 93, "out_of_distribution": 43}}
TABLE2_EPISODES_DEFAULT = 375  # ~489 k samples, as Table I
TABLE2_EPISODES_AUGMENTED = 3100  # ~4.19 M samples at ~1350 per episode
TABLE2_TILT_DRAWS = 62  # tilts drawn for the augmented data, 50 demonstrations each at scale 1
TABLE2_TRIALS = 100
TABLE2_HIDDEN = {"gcev": (128,) * 3, "cev": (128,) * 7}  # the paper's networks: 2.3 times the parameters for CEV


def table2(out: str | Path, scale: float = 1.0, workers: int = 2, seed: int = 0, progress: bool = True,
           backend: str = "local", address: str | None = None, hole_error_m: float = 0.0,
           max_epochs: int | None = None) -> dict:
    """Collect, train and evaluate Table II into ``out`` (a Table I folder's data_gic and gic_gcev.pt are reused)."""
    import numpy as np

    from gac_runtime.apps.evaluate import _run_jobs
    from gac_runtime.control.task import load_task, tilted
    from gac_runtime.learning.policy import load_checkpoint

    if not 0 < scale <= 1:
        raise UsageError(f"--scale: expected a number in (0, 1], got {scale}")
    _check_hole_error(hole_error_m)
    n_def = max(4, round(TABLE2_EPISODES_DEFAULT * scale))
    n_aug = max(8, round(TABLE2_EPISODES_AUGMENTED * scale))
    draws = max(2, round(TABLE2_TILT_DRAWS * scale))
    trials = max(2, round(TABLE2_TRIALS * scale))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runtime_config = str(_runtime_config(out, TABLE1))
    t0 = time.monotonic()
    stages: dict = {}
    rng = np.random.default_rng([seed, 2])
    tilts = rng.uniform(-90.0, 90.0, draws)
    sets = {"data_gic": [(_task_file(out, "paper_train", hole_error_m), n_def, seed)]}
    per = [n_aug // draws + (1 if k < n_aug % draws else 0) for k in range(draws)]
    train_tilt = _task_file(out, "paper_tilt", hole_error_m)
    sets["data_gic_aug"] = [(f"{train_tilt}@{phi:.3f}", n, seed + 100_000 * (k + 1)) for k, (phi, n) in enumerate(zip(tilts, per))]
    jobs = dict(workers=workers, runtime_config=runtime_config, progress=progress, backend=backend, address=address)
    for name, parts in sets.items():
        for k, (task, n, s0) in enumerate(parts):
            data = out / name if name == "data_gic" else out / name / f"draw{k:03d}"
            _collect_into(data, task, n, s0, "gic", stages, f"collect_{name}", **jobs)
    checkpoints = {}
    for ck_name, inp, dirs in (("gic_gcev.pt", "gcev", [out / "data_gic"]),
                               ("gic_cev_aug.pt", "cev", sorted((out / "data_gic_aug").glob("draw*")))):
        ck = out / ck_name
        info = _train_once(ck, dirs, _train_cfg(inp, seed, max_epochs, hidden=TABLE2_HIDDEN[inp]), progress)
        checkpoints[load_checkpoint(ck).method] = (str(ck), info)
    base = load_task(_task_file(out, "paper_tilt", hole_error_m)).cfg
    proto = load_task("paper_default").cfg  # the paper's test protocol: its starts, 10 s, no stuck check
    base = replace(base, start=proto.start, time_limit_s=proto.time_limit_s, stuck=proto.stuck)
    erng = np.random.default_rng([seed, 3])
    regimes = {"in_distribution": erng.uniform(-90.0, 90.0, trials),
               "out_of_distribution": erng.choice([-1.0, 1.0], trials) * erng.uniform(90.0, 135.0, trials)}
    jobs = []
    for m, (ck, _) in checkpoints.items():
        c = load_checkpoint(ck)
        for regime, angles in regimes.items():
            for i, phi in enumerate(angles):
                tcfg = tilted(base, "x", float(phi), name=f"paper_tilt@{phi:.2f}")
                jobs.append({"method": m, "task": tcfg.name, "task_cfg": tcfg, "angle_deg": float(phi), "regime": regime,
                             "seed": 1000 + i, "law": c.law, "input": c.input, "checkpoint": ck, "runtime_config": runtime_config})
    t_eval = time.monotonic()
    details = _run_jobs(jobs, workers, progress, "eval table2", backend, address)
    regime_of = {(j["method"], j["seed"], j["angle_deg"]): j["regime"] for j in jobs}
    for d in details:
        d["regime"] = regime_of[(d["method"], d["seed"], d["angle_deg"])]
    results = {m: {r: {"trials": trials, "successes": sum(d["success"] for d in details if d["method"] == m and d["regime"] == r)}
                   for r in regimes} for m in checkpoints}
    differences = list(TABLE1.differences[1:]) + [_hole_note("paper_tilt"), _contact_note("paper_tilt")] + _epochs_note(max_epochs) + [
        f"Augmented data: {draws} tilts drawn from U(-90, 90) deg about x, {n_aug} demonstrations spread over them, on "
        "the arbitrary-tilt placement (paper_tilt: the paper's circle about (0.65, 0, 0.65), its entrance 0.419 m from "
        "the centre instead of 0.56 m, moved out by the tool-length difference as the Table I holes); the paper draws a "
        "tilt per demonstration.",
        "Tests: one tilt drawn per trial, with the paper's test starts and 10 s limit (paper_default's protocol).",
        "Calibration: " + (f"every hole within +-{hole_error_m * 1e3:g} mm of where the controller is told."
                           if hole_error_m else "the controller is told the exact hole pose.")]
    setup = (f"GIC+GCEV from {n_def} demonstrations on the default hole, GIC+CEV from {n_aug} on {draws} tilts in "
             f"U(-90, 90) deg; {trials} trials per cell, each on a tilt drawn in its range")
    summary = {"table": "II", "scale": scale, "setup": setup, "episodes_default": n_def, "episodes_augmented": n_aug, "tilt_draws": draws,
               "train_tilts_deg": [round(float(t), 3) for t in tilts], "trials_per_task": trials, "train_task": "paper_train",
               "hole_error_m": hole_error_m, "results": results, "tasks": list(regimes), "paper": PAPER_TABLE2,
               "cells": _cells(results, PAPER_TABLE2), "training": {m: t for m, (_, t) in checkpoints.items()},
               "networks": {"GIC+GCEV": list(TABLE2_HIDDEN["gcev"]), "GIC+CEV": list(TABLE2_HIDDEN["cev"])},
               "differences": differences, "stages": stages, "wall_time_s": time.monotonic() - t0,
               "eval_wall_time_s": time.monotonic() - t_eval, "details": details}
    _write(summary, out, "table2")
    return summary


def _collect_into(data: Path, task: str, n: int, seed: int, law: str, stages: dict, stage: str, *, workers: int,
                  runtime_config: str, progress: bool, backend: str, address: str | None,
                  period: float | None = None) -> None:
    """Demonstrations into ``data`` until it holds ``n`` episodes (a folder's existing ones are kept and resumed
    from); what was collected is added to ``stages[stage]``."""
    from gac_runtime.data.dataset import episode_files

    have = len(episode_files(data)) if data.exists() else 0
    if have >= n:
        return
    r = collect(task, n - have, workers, data, seed, runtime_config, law=law, period=period, progress=progress,
                resume=have > 0, backend=backend, address=address)
    st = stages.setdefault(stage, {"episodes": 0, "successes": 0, "samples": 0, "wall_time_s": 0.0})
    for key in st:
        st[key] += r[key]


def _train_cfg(inp: str, seed: int, max_epochs: int | None, **kw):
    """The tables' training set-up: early stopping, at most ``max_epochs`` epochs when given (the paper: 40)."""
    from gac_runtime.learning.train import TrainConfig

    if max_epochs is not None:
        if max_epochs < 1:
            raise UsageError(f"--epochs: expected at least 1, got {max_epochs}")
        kw["max_epochs"] = max_epochs
    return TrainConfig(input=inp, seed=seed, **kw)


def _epochs_note(max_epochs: int | None) -> list[str]:
    return [] if max_epochs is None else [f"Training: at most {max_epochs} epochs per policy trained in this run (early "
                                          "stopping within them; a reused checkpoint keeps how it was trained)."]


def _train_once(ck: Path, dirs: list, cfg, progress: bool) -> dict:
    """Train ``ck`` from ``dirs`` unless it exists; its training figures, kept beside it in ``<stem>.train.json``
    (so that a reused checkpoint reports them too; {} for one trained elsewhere)."""
    from gac_runtime.learning.train import train

    info = ck.with_name(f"{ck.stem}.train.json")
    if not ck.exists():
        r = train(dirs, ck, cfg, progress=progress)
        info.write_text(json.dumps({k: r.get(k) for k in ("samples", "epochs", "best_val_loss", "wall_time_s")}) + "\n")
    return json.loads(info.read_text()) if info.exists() else {}


def _transfer_test(results: dict, tasks) -> dict:
    """Per hole: the one-sided Fisher exact p that GIC+GCEV beats CIC+CEV by chance alone (the paper's claim; on an
    admittance table GAC+GCEV and CAC+CEV)."""
    a, b = results.get("GIC+GCEV", results.get("GAC+GCEV")), results.get("CIC+CEV", results.get("CAC+CEV"))
    if a is None or b is None:
        return {}
    return {t: fisher_one_sided(a[t]["successes"], a[t]["trials"], b[t]["successes"], b[t]["trials"]) for t in tasks}


def table1(out: str | Path, scale: float = 1.0, **kw) -> dict:
    return reproduce("table1", out, scale, **kw)


def _check_hole_error(hole_error_m: float) -> None:
    if not 0 <= hole_error_m <= 0.01:
        raise UsageError(f"--hole-error-mm: expected 0 to 10 mm, got {hole_error_m * 1e3:g}")


def _task_file(out: Path, name: str, hole_error_m: float) -> str:
    """The shipped task, or (with a hole-pose error) a copy of it in ``out`` carrying the error."""
    if not hole_error_m:
        return name
    import yaml

    from gac_runtime.common import resources

    d = yaml.safe_load(resources.task_path(name).read_text())
    d["hole"]["pose_error"] = {"position_m": [hole_error_m, hole_error_m, 0.0], "rpy_deg": [0.0, 0.0, 0.0]}
    path = out / "tasks" / f"{name}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"# gac reproduce: the shipped {name} with a hole-pose error of +-{hole_error_m * 1e3:g} mm\n"
                    + yaml.safe_dump(d, sort_keys=False))
    return str(path)


def table_overrides(spec: TableSpec) -> dict:
    """The run-config keys a table changes from the shipped runtime.yaml (its folder's runtime.yaml holds them; a
    run in-process takes them as overrides): the widened workspace box and the dropped force stops."""
    ov = {} if spec.robot is None else {"robot.model": spec.robot}
    if spec.workspace is not None:
        ov["safety.workspace.min"], ov["safety.workspace.max"] = list(spec.workspace[0]), list(spec.workspace[1])
    if spec.force_stop_n is not None:
        ov["safety.max_force_n"] = ov["link.sim.emulator.force_limit_n"] = spec.force_stop_n
    return ov


def _runtime_config(out: Path, spec: TableSpec) -> Path:
    """The shipped runtime config with the table's overrides, written where the table is."""
    import yaml

    from gac_runtime.common import resources
    from gac_runtime.common.config import Override, apply_overrides

    d = yaml.safe_load(resources.config_path("runtime.yaml").read_text())
    d = apply_overrides(d, [Override(k, v, f"Table {spec.name}") for k, v in table_overrides(spec).items()])
    what = "the shipped runtime.yaml"
    if spec.workspace is not None:
        what += f", workspace box {list(spec.workspace[0])}..{list(spec.workspace[1])} m (the paper's holes reach past the shipped one)"
    if spec.force_stop_n is not None:
        what += f", force stops dropped ({spec.force_stop_n:g} N; the paper had none)"
    path = out / "runtime.yaml"
    path.write_text(f"# gac reproduce (Table {spec.name}): {what}\n" + yaml.safe_dump(d, sort_keys=False))
    return path


def _cells(results: dict, paper_table: dict) -> dict:
    """Per method and task: ours (k/n, %, Wilson 95 %), the paper's %, and whether the paper's lies in ours or below."""
    cells: dict = {}
    for m, row in results.items():
        for t, r in row.items():
            k, n = r["successes"], r["trials"]
            lo, hi = wilson_interval(k, n)
            paper = paper_table.get(m, {}).get(t)
            cells.setdefault(m, {})[t] = {
                "successes": k, "trials": n, "percent": 100.0 * k / n, "wilson95": [100.0 * lo, 100.0 * hi], "paper": paper,
                # the paper's lies in ours, or below it (ours higher); 1e-9: at k = n the bound is 1 - 1e-16
                "paper_in_interval_or_ours_higher": None if paper is None else bool(paper <= 100.0 * hi + 1e-9)}
    return cells


COMPARABLE_TRIALS = 30  # fewer trials per cell than this, at a fraction of the paper's size: too few to compare


def comparable(summary: dict) -> bool:
    """Whether a run's cells can be held against the paper's: at the paper's own size, or with enough trials."""
    return summary["scale"] >= 1.0 or summary["trials_per_task"] >= COMPARABLE_TRIALS


def markdown(summary: dict) -> str:
    tasks = summary["tasks"]
    compare = comparable(summary)
    setup = summary.get("setup") or (f"{summary['episodes_per_law']} demonstrations per law on {summary['train_task']}, "
                                     f"{summary['trials_per_task']} trials per cell")
    title = summary.get("title") or f"Table {summary['table']} as the paper ran it"
    each = "ours % [Wilson 95 %] / paper %" if summary["paper"] else "ours % [Wilson 95 %] (—: no paper's number)"
    lines = [f"{title} (scale {summary['scale']:g}: {setup}). Each cell: {each}.",
             "", "| Method | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]
    for m, row in summary["cells"].items():
        cells = []
        for t in tasks:
            c = row[t]
            mark = "" if not compare or c["paper_in_interval_or_ours_higher"] in (None, True) else " ✗"
            cells.append(f"{c['percent']:.0f} [{c['wilson95'][0]:.0f}–{c['wilson95'][1]:.0f}] / "
                         f"{'—' if c['paper'] is None else c['paper']}{mark}")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    if compare:
        lines += ["", "✗: the paper's number lies above our interval."] if summary["paper"] else []
    else:
        lines += ["", f"**Too small to compare**: at {summary['scale']:g} of the paper's size, {summary['trials_per_task']} "
                      f"trial(s) per cell (and the demonstrations scaled alike) cannot tell one success rate from another; "
                      "no cell is marked against the paper's. Run without --scale (or with ≥ "
                      f"{COMPARABLE_TRIALS} trials per cell) to compare."]
    if summary.get("transfer_test"):
        lines.append("GIC+GCEV against CIC+CEV, one-sided Fisher exact p: " + ", ".join(
            f"{t} {p:.2g}" for t, p in summary["transfer_test"].items()) + ".")
    for m, t in summary.get("training", {}).items():
        net = summary.get("networks", {}).get(m)
        lines.append(f"- {m}: {t.get('samples', '?')} samples, {t.get('epochs', '?')} epochs, trained in "
                     f"{t.get('wall_time_s') or float('nan'):.0f} s" + (f", hidden layers {net}" if net else ""))
    lines += ["", "Differences from the paper's set-up:"]
    lines += [f"- {d}" for d in summary["differences"]]
    return "\n".join(lines) + "\n"


def _write(summary: dict, out: Path, table: str) -> None:
    summary["comparable"] = comparable(summary)  # False: too small a run to hold against the paper's numbers
    (out / f"{table}.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    (out / f"{table}.md").write_text(markdown(summary))
    bar_chart({"results": summary["results"], "tasks": summary["tasks"], "trials_per_task": summary["trials_per_task"]},
              out / f"{table}.png", title=f"Table {summary['table']} reproduced ({summary['trials_per_task']} trials per "
              "cell" + ("; x: the paper's)" if summary["paper"] else ")"), reference=summary["paper"])
    log.info("table_written", table=summary["table"], out=str(out))
