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
from dataclasses import replace
from pathlib import Path

import numpy as np

from gac_runtime.common import log
from gac_runtime.common.config import load
from gac_runtime.robots import LRMATE200ID7L
from gac_runtime.robots.base import RobotState
from gac_runtime.robots.sim import SimRobot
from gac_runtime.runtime import RunConfig, RecordConfig, Runtime
from gac_runtime.control.task import load_task
from gac_runtime.transport.protocol import ErrorCode, StatusBits

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=20000)
    args = ap.parse_args()
    log.configure("error")
    tmp = tempfile.mkdtemp(prefix="gac_bench_rec_")
    cfg = load(CONFIGS / "runtime.yaml", RunConfig)
    cfg = replace(cfg, record=RecordConfig(dir=tmp, auto=True), gain_channel=replace(cfg.gain_channel, enabled=False))
    task = load_task("default")
    rt = Runtime(cfg, SimRobot(LRMATE200ID7L), task)
    rt._start_recording()
    q = np.array(LRMATE200ID7L.q_home)
    st = RobotState(0, 0.0, StatusBits.READY, ErrorCode.NONE, q, np.zeros(6), np.zeros(6), 0, 0, 0)
    rt.kin.update(q)
    g = rt.kin.pose()
    e_G = np.zeros(6)
    k = rt.mapping.gains(np.zeros(6))
    d = rt.mapping.damping(k)
    samples = np.empty(args.ticks, dtype=np.int64)
    gc.disable()
    for i in range(args.ticks):
        st.seq = i
        t0 = time.perf_counter_ns()
        rt._record(i * 0.008, i, st, e_G, g, k, d, np.zeros(6), np.zeros(6), 1.0)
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
