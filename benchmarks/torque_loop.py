"""The torque-mode loop at 1 kHz (issue 13 item 3): GIC on the torque-driven arm, deadline misses beside the VM's own.

- runtime: the real Runtime loop (pacing fixed_rate, period 1 ms) running GIC against the in-process torque-driven
  arm, on a task that cannot end early (the goal hovers 5 cm above the hole) for ``--seconds``; its deadline misses,
  wake-up lateness and tick time. The arm's physics (one 1 ms MuJoCo step) runs inside each tick here: on a cell the
  robot's controller does it, so the tick is an upper bound of the runtime's own.
- baseline: a pure spin loop for as long: the gaps over 0.2 ms it saw are time the host took from any loop.
Target: under 0.1 % deadline misses at 1 kHz, with the baseline's share said.
Run: .venv/bin/python benchmarks/torque_loop.py [--seconds S]
"""

import argparse
import json
from dataclasses import replace

from loop_lateness import preemption  # the same pure-spin baseline as the admittance loop's benchmark

from gac_runtime.common import log
from gac_runtime.control.schema import PoseConfig
from gac_runtime.control.task import Task, load_task
from gac_runtime.runtime import Runtime, load_run_config, make_robot
from gac_runtime.runtime.config import torque_overrides

PERIOD = 0.001


def hover_task(seconds: float) -> Task:
    base = load_task("default")
    goal = PoseConfig((0.0, 0.0, 0.05), base.cfg.goal.rpy_deg)
    return Task(replace(base.cfg, name="hover", time_limit_s=seconds, goal=goal,
                        stuck=replace(base.cfg.stuck, duration_s=seconds + 1.0)))


def runtime(seconds: float) -> dict:
    task = hover_task(seconds)
    cfg = load_run_config(overrides={**torque_overrides(PERIOD), "controller.law": "gic", "loop.pacing": "fixed_rate",
                                     "link.sim.emulator.watchdog_cycles": 80, "gain_channel.enabled": False})
    s = Runtime(cfg, make_robot(cfg, task), task).run()
    return {"stop_reason": str(s.stop_reason), "ticks": s.ticks, "deadline_misses": s.deadline_misses,
            "miss_percent": 100.0 * s.deadline_misses / max(1, s.ticks), "wake_late_us": s.wake_late_us,
            "tick_compute_us_incl_inprocess_physics": s.tick_compute_us, "tick_cpu_us": s.tick_cpu_us,
            "sections_us": s.sections_us}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0, help="length of the loop run and of the baseline")
    args = ap.parse_args()
    log.configure("warning")
    base = preemption(args.seconds)
    run = runtime(args.seconds)
    out = {"benchmark": "torque_loop", "period_ms": PERIOD * 1e3, "law": "gic",
           "target": "1 kHz torque loop: deadline misses < 0.1 %", "runtime": run, "baseline_pure_spin": base,
           "meets_target": run["miss_percent"] < 0.1}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
