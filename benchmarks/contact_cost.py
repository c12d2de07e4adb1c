"""What the paper tasks' stiffer contact costs the emulator, and what it buys: per emulator cycle (8 ms of physics,
the whole cycle: command check, servo, mj_steps, F/T, penetration probe) in expert insertions on the 0.05 mm hole, with
the shipped contact and with MuJoCo's default; beside it the deepest the peg sank into the walls. Prints JSON.

Issue 11 (item 4): interpenetration below half the clearance at 0.05 mm, measured, and its cost in emulator speed.
Run: .venv/bin/python benchmarks/contact_cost.py [--episodes N]
"""

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from gac_runtime.apps.expert import ExpertSchedule, ScriptedExpert
from gac_runtime.common import log
from gac_runtime.control.task import ContactConfig, Task, load_task
from gac_runtime.core.mapping import PAPER_MAPPING
from gac_runtime.runtime import Runtime, load_run_config, make_robot


def run(task: Task, episodes: int) -> dict:
    cycle_s, pen, ok = [], [], 0
    for seed in range(episodes):
        cfg = load_run_config(overrides={"gain_channel.enabled": False, "loop.pacing": "robot", "link.kind": "sim",
                                         "link.sim.seed": seed})
        robot = make_robot(cfg, task)
        ctl = robot.controller
        inner = ctl.cycle

        def timed(command, inner=inner):
            t0 = time.perf_counter_ns()
            status = inner(command)
            cycle_s.append(time.perf_counter_ns() - t0)
            return status

        ctl.cycle = timed
        s = Runtime(cfg, robot, task, source=ExpertSchedule(ScriptedExpert(seed=seed), PAPER_MAPPING)).run()
        ok += s.success
        pen.append(ctl.session_peak_penetration_m)
    c = np.array(cycle_s) / 1e3
    return {"episodes": episodes, "successes": ok, "cycles": int(c.size), "cycle_us_p50": round(float(np.percentile(c, 50)), 1),
            "cycle_us_mean": round(float(c.mean()), 1), "cycle_us_p99": round(float(np.percentile(c, 99)), 1),
            "peak_penetration_mm_max": round(max(pen) * 1e3, 4),
            "peak_penetration_mm_median": round(float(np.median(pen)) * 1e3, 4)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=12)
    args = ap.parse_args()
    log.configure("error")
    shipped = load_task("paper_hw_default")
    default = Task(replace(shipped.cfg, hole=replace(shipped.cfg.hole, contact=ContactConfig())))
    out = {"task": "paper_hw_default", "clearance_mm": shipped.hole_geometry.clearance * 1e3,
           "shipped_contact": {"solref": list(shipped.cfg.hole.contact.solref), "solimp": list(shipped.cfg.hole.contact.solimp),
                               **run(shipped, args.episodes)},
           "mujoco_default_contact": run(default, args.episodes)}
    out["cost_ratio_mean"] = round(out["shipped_contact"]["cycle_us_mean"] / out["mujoco_default_contact"]["cycle_us_mean"], 3)
    out["target_penetration_below_mm"] = out["clearance_mm"] / 2
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
