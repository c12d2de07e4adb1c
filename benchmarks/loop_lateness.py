"""Loop timing at 8 / 4 / 1 ms periods. Prints JSON.

Two measurements per period:
- timer: the Rate (sleep until spin_s before the deadline, then spin) with the kinematics + law work of one
  tick inside; wake-up lateness and deadline misses.
- runtime: the real Runtime loop (pacing fixed_rate) against the in-process emulated robot whose cycle equals
  the period, on the default task, until the peg is in; its summary's lateness and deadline misses.
Target (issue: runtime): at 1 ms, under 0.1 % deadline misses on an idle machine.
Run: .venv/bin/python benchmarks/loop_lateness.py [--seconds S]
"""

import argparse
import gc
import json
import time

import numpy as np

from gac_runtime.common.timing import Rate
from gac_runtime.control.task import load_task
from gac_runtime.core.laws import make_law
from gac_runtime.core.mapping import PAPER_MAPPING
from gac_runtime.model.kinematics import Kinematics
from gac_runtime.robots import LRMATE200ID7L as robot
from gac_runtime.runtime import Runtime, load_run_config, make_robot


def pct(a):
    a = np.asarray(a) / 1e3
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "p99.9": float(np.percentile(a, 99.9)), "max": float(a.max())}


def timer(period: float, seconds: float) -> dict:
    kin = Kinematics(robot)
    law = make_law("gac", [4, 4, 4, 1, 1, 1], period, np.array(robot.qdot_max))
    g_d = kin.forward(robot.q_home)
    k = PAPER_MAPPING.gains(np.zeros(6))
    d = PAPER_MAPPING.damping(k)
    n = int(seconds / period)
    late = np.empty(n, dtype=np.int64)
    compute = np.empty(n, dtype=np.int64)
    rate = Rate(period)
    gc.collect()
    gc.disable()
    rate.start()
    for i in range(n):
        t0 = time.perf_counter_ns()
        kin.update(robot.q_home)
        law.step(kin.pose(), g_d, kin.jacobian_body(), np.zeros(6), k, d)
        compute[i] = time.perf_counter_ns() - t0
        late[i] = rate.wait()
    gc.enable()
    return {"ticks": n, "deadline_misses": rate.overruns, "miss_percent": 100.0 * rate.overruns / n,
            "wake_late_us": pct(late), "tick_compute_us": pct(compute)}


def runtime(period: float) -> dict:
    stale = max(10, int(round(0.08 / period)))
    cfg = load_run_config(overrides={"controller.period_s": period, "loop.pacing": "fixed_rate", "loop.stale_ticks": stale,
                                     "link.kind": "sim", "link.sim.emulator.cycle_s": period,
                                     "link.sim.emulator.watchdog_cycles": stale})
    task = load_task("default")
    s = Runtime(cfg, make_robot(cfg, task), task).run()
    return {"success": s.success, "ticks": s.ticks, "deadline_misses": s.deadline_misses,
            "miss_percent": 100.0 * s.deadline_misses / max(1, s.ticks), "wake_late_us": s.wake_late_us,
            "tick_compute_us_incl_inprocess_physics": s.tick_compute_us}


def preemption(seconds: float = 3.0) -> dict:
    """Platform baseline: gaps > 0.2 ms seen by a pure spin loop (no sleep, no work): time the host took away."""
    end = time.perf_counter_ns() + int(seconds * 1e9)
    last = time.perf_counter_ns()
    gaps = []
    while last < end:
        now = time.perf_counter_ns()
        if now - last > 200_000:
            gaps.append(now - last)
        last = now
    g = np.array(gaps or [0]) / 1e6
    return {"seconds": seconds, "gaps_over_0.2ms": len(gaps), "stolen_ms": float(g.sum()), "max_gap_ms": float(g.max())}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=5.0, help="timer run length per period")
    args = ap.parse_args()
    from gac_runtime.common import log

    log.configure("warning")
    out = {"benchmark": "loop_lateness", "target": "period 1 ms: deadline misses < 0.1 %", "platform_preemption": preemption(), "periods": {}}
    for period in (0.008, 0.004, 0.001):
        out["periods"][f"{period * 1e3:g}ms"] = {"timer": timer(period, args.seconds), "runtime": runtime(period)}
    out["meets_target"] = out["periods"]["1ms"]["timer"]["miss_percent"] < 0.1
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
