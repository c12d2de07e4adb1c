"""What recording costs the loop: per-tick time of filling and committing one record. Prints JSON.

Measures the runtime's own ``_record`` path (row fill + commit, with the writer thread fsyncing every 100 ms)
and, for comparison, a tick of kinematics + law. Target (issue: recorder): recording must not cost the loop
its deadline, i.e. a small fraction of the 8 ms (and 1 ms) period.
Run: .venv/bin/python benchmarks/recorder_cost.py [--ticks N]
"""

import argparse
import gc
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from gac_runtime.common import log
from gac_runtime.control.step import TickResult
from gac_runtime.control.task import load_task
from gac_runtime.model.state import RobotState, RobotStatus
from gac_runtime.robots import LRMATE200ID7L
from gac_runtime.robots.sim import SimRobot
from gac_runtime.runtime import Runtime, load_run_config


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=20000)
    args = ap.parse_args()
    log.configure("error")
    with tempfile.TemporaryDirectory(prefix="gac_bench_rec_") as tmp:
        _measure(args, tmp)


def _measure(args: argparse.Namespace, tmp: str) -> None:
    cfg = load_run_config(overrides={"record.dir": tmp, "record.auto": True, "gain_channel.enabled": False})
    task = load_task("default")
    rt = Runtime(cfg, SimRobot(LRMATE200ID7L), task)
    rt._start_recording()
    q = np.array(LRMATE200ID7L.q_home)
    st = RobotState(0, 0.0, RobotStatus(ready=True, code=1), q, np.zeros(6), np.zeros(6), 0)
    rt.step.observe(st)
    k = rt.mapping.gains(np.zeros(6))
    r = TickResult(T_e=np.zeros(6), e_G=np.zeros(6), k=k, d=rt.mapping.damping(k))
    rt._ticks = 0
    samples = np.empty(args.ticks, dtype=np.int64)
    gc.disable()
    for i in range(args.ticks):
        st.seq = i
        t0 = time.perf_counter_ns()
        rt._record(i * 0.008, st, r, np.zeros(6))
        samples[i] = time.perf_counter_ns() - t0
    gc.enable()
    rt._stop_recording({"success": True})
    us = samples[100:] / 1e3
    size = sum(p.stat().st_size for p in Path(tmp).glob("*.gacrec"))
    print(json.dumps({
        "benchmark": "recorder_cost",
        "what": "Runtime._record: fill one record (e_C, h^-1 included) and commit; writer thread fsyncs every <= 100 ms",
        "ticks": args.ticks,
        "record_us": {"p50": float(np.percentile(us, 50)), "p99": float(np.percentile(us, 99)), "max": float(us.max())},
        "bytes_per_record": size / args.ticks,
        "fraction_of_8ms_period_p99": float(np.percentile(us, 99)) / 8000.0,
    }, indent=2))


if __name__ == "__main__":
    main()
