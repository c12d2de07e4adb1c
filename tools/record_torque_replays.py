"""Record tests/data/replay_torque: the states an in-process run read, per arm, task and law (the torque laws on both
arms; the FR3's admittance laws, whose seven joints the LR Mate's gac-link recordings of tests/data/replay lack).

    .venv/bin/python tools/record_torque_replays.py [--out tests/data/replay_torque] [--max-states 1500]

Each run is the shipped config with the in-process emulator (the LR Mate at 2 ms, the FR3 at 1 ms as over FCI;
torque-driven for GIC and CIC), the shipped phase schedule, seed 3, the reference path (controller.fast_path false). Every status the runtime read is
kept (reset, bias and control alike, up to --max-states) as ReplayRobot reads them: seq, bits, q, qdot, wrench.
tests/test_compiled_tick.py replays them through the reference, the kernels and the compiled tick.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from gac_runtime.common import log as gac_log
from gac_runtime.control.task import load_task
from gac_runtime.runtime import Runtime, load_run_config, make_robot
from gac_runtime.runtime.config import in_process_overrides

RUNS = [("lrmate200id7l", task, law, 0.002) for task in ("default", "case1", "case2") for law in ("gic", "cic")] + \
       [("fr3", task, law, 0.001) for task in ("default", "case1") for law in ("gic", "cic", "gac", "cac")]


def record(robot_model: str, task_name: str, law: str, period_s: float, max_states: int) -> tuple[dict, dict]:
    ov = {"controller.law": law, "controller.fast_path": False, "loop.pacing": "robot", "gain_channel.enabled": False,
          "link.sim.seed": 3, "robot.model": robot_model, **in_process_overrides(law, period_s)}
    cfg = load_run_config(None, ov, task=task_name)
    task = load_task(task_name)
    robot = make_robot(cfg, task)
    states = []
    connect, read = robot.connect, robot.read_state

    def keep(s):
        if s is not None and len(states) < max_states:
            states.append(s)
        return s

    robot.connect = lambda *a, **k: keep(connect(*a, **k))
    robot.read_state = lambda *a, **k: keep(read(*a, **k))
    s = Runtime(cfg, robot, task).run()
    rec = {"seq": np.array([x.seq for x in states]), "bits": np.array([x.status.code for x in states]),
           "q": np.array([x.q for x in states]), "qdot": np.array([x.qdot for x in states]),
           "wrench": np.array([x.wrench for x in states])}
    return rec, {"stop_reason": str(s.stop_reason), "ticks": s.ticks, "states": len(states), "period_s": period_s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="tests/data/replay_torque")
    ap.add_argument("--max-states", type=int, default=1500)
    ap.add_argument("--only", nargs="+", metavar="NAME", help="record these runs (e.g. fr3_case1_gac); the others' "
                    "files and outcomes are kept")
    a = ap.parse_args()
    gac_log.configure("error")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    names = [f"{r}_{t}_{law}" for r, t, law, _ in RUNS]
    unknown = sorted(set(a.only or ()) - set(names))
    if unknown:
        ap.error(f"--only: no such run {', '.join(unknown)}; runs: {', '.join(names)}")
    kept = out / "outcomes.json"
    outcomes = json.loads(kept.read_text()) if a.only and kept.exists() else {}
    for robot_model, task, law, period in RUNS:
        name = f"{robot_model}_{task}_{law}"
        if a.only and name not in a.only:
            continue
        rec, outcomes[name] = record(robot_model, task, law, period, a.max_states)
        np.savez_compressed(out / f"{name}.npz", **rec)
        print(name, outcomes[name])
    (out / "outcomes.json").write_text(json.dumps(outcomes, indent=1) + "\n")


if __name__ == "__main__":
    main()
