"""Success of the shipped fixed-gain schedule per task and law, on the in-process robot. Prints a markdown table.

Each trial is what `gac run --link sim --pacing robot --task T --law L --seed S` runs (S = 0 .. trials-1); the torque
laws (gic, cic) add `--actuation torque --period 0.002` (the paper's torque-driven arm at 500 Hz).
Run: .venv/bin/python tools/fixed_schedule_transfer.py [--trials N] [--laws gac,cac,gic,cic] [--json PATH]
"""

import argparse
import json
from pathlib import Path

from gac_runtime.common import log
from gac_runtime.control.task import load_task
from gac_runtime.runtime import Runtime, load_run_config, make_robot
from gac_runtime.runtime.config import torque_overrides

TASKS = ["default", "case1", "case2", "case3", "hw_case1", "hw_case2"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=6)
    ap.add_argument("--laws", default="gac,cac,gic,cic")
    ap.add_argument("--json")
    args = ap.parse_args()
    log.configure("error")
    results: dict = {}
    for law in args.laws.split(","):
        torque = torque_overrides() if law in ("gic", "cic") else {}
        for name in TASKS:
            task = load_task(name)
            ok = 0
            for seed in range(args.trials):
                cfg = load_run_config(task=name, overrides={"loop.pacing": "robot", "controller.law": law,
                                                            "link.kind": "sim", "link.sim.seed": seed, **torque})
                ok += Runtime(cfg, make_robot(cfg, task), task).run().success
            results.setdefault(law, {})[name] = {"trials": args.trials, "successes": ok}
    print("| law | " + " | ".join(TASKS) + " |")
    print("|---|" + "---|" * len(TASKS))
    for law, row in results.items():
        print(f"| {law.upper()} | " + " | ".join(f"{row[t]['successes']}/{row[t]['trials']}" for t in TASKS) + " |")
    if args.json:
        Path(args.json).write_text(json.dumps({"results": results}, indent=2))


if __name__ == "__main__":
    main()
