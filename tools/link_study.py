"""The same seeded episodes in-process and over the real protocols (Stream Motion + Net F/T, UDP on 127.0.0.1),
and success against the controller's command-to-motion delay. Prints markdown; --json writes the numbers.

  .venv/bin/python tools/link_study.py --pairs 50 --delays 0,20,40,60,80,100,150,200 --trials 20

Pairs: trial i runs `default` (and the tasks given) with start seed i on the in-process robot and on the emulated J519
controller in lockstep (its own thread here, the same emulated controller); McNemar's exact test on the discordant
pairs says whether the link changes success. Delay: the Stream Motion emulator holds each command for D ms before the
servo sees it (as users report of real controllers, ~60 ms).
"""

import argparse
import json
import math
import threading
from pathlib import Path

from gac_runtime.common import log
from gac_runtime.control.task import load_task
from gac_runtime.emulator.config import EmulatorConfig
from gac_runtime.emulator.controller import EmulatedController
from gac_runtime.emulator.netft_server import NetFtServer, NetFtServerConfig
from gac_runtime.emulator.stream_motion_server import StreamMotionEmulatorConfig, StreamMotionServer
from gac_runtime.model.registry import get_robot
from gac_runtime.runtime import Runtime, load_run_config, make_robot


def run_sim(task: str, seed: int, overrides: dict) -> dict:
    cfg = load_run_config(task=task, overrides={"link.kind": "sim", "link.sim.seed": seed, "gain_channel.enabled": False,
                                                "loop.pacing": "robot", **overrides})
    t = load_task(task)
    s = Runtime(cfg, make_robot(cfg, t), t).run()
    return {"success": s.success, "stop_reason": str(s.stop_reason), "peak_force_n": s.peak_force_n}


def run_stream_motion(task: str, seed: int, delay_s: float, overrides: dict) -> dict:
    t = load_task(task)
    c = EmulatedController(get_robot("lrmate200id7l"), EmulatorConfig(lockstep_timeout_s=10.0), t, seed=seed)
    netft = NetFtServer(NetFtServerConfig(port=0), lambda: c.last_wrench)
    srv = StreamMotionServer(c, "127.0.0.1", 0, "lockstep", StreamMotionEmulatorConfig(delay_s=delay_s), netft)
    th = threading.Thread(target=srv.serve, kwargs={"max_sessions": 1, "max_duration_s": 120}, daemon=True)
    th.start()
    cfg = load_run_config(task=task, overrides={
        "link.kind": "stream-motion", "link.stream_motion.robot_port": srv.address[1], "link.ft.source": "rdt",
        "link.ft.port": netft.address[1], "link.ft.timeout_s": 1.0, "loop.stale_ticks": 1250, "gain_channel.enabled": False,
        "loop.pacing": "robot", **overrides})
    s = Runtime(cfg, make_robot(cfg, t), t).run()
    th.join(20)
    return {"success": s.success, "stop_reason": str(s.stop_reason), "peak_force_n": max(s.peak_force_n, c.counters.peak_force_n),
            "alarms": srv.alarms}


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value for b, c discordant pairs."""
    n = b + c
    if n == 0:
        return 1.0
    k = min(b, c)
    p = sum(math.comb(n, i) for i in range(k + 1)) / 2**n
    return min(1.0, 2 * p)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=50)
    ap.add_argument("--tasks", default="default,case1")
    ap.add_argument("--delays", default="0,20,40,60,80,100,150,200", help="ms")
    ap.add_argument("--trials", type=int, default=20, help="per delay")
    ap.add_argument("--delay-task", default="default")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="run-config overrides for both")
    ap.add_argument("--json")
    args = ap.parse_args()
    log.configure("error")
    import yaml

    overrides = {k: yaml.safe_load(v) for k, v in (kv.split("=", 1) for kv in args.set)}
    out: dict = {"pairs": {}, "delay": {}}
    if args.pairs:
        for task in args.tasks.split(","):
            rows = [(run_sim(task, i, overrides), run_stream_motion(task, i, 0.0, overrides)) for i in range(args.pairs)]
            b = sum(a["success"] and not s["success"] for a, s in rows)
            c = sum(s["success"] and not a["success"] for a, s in rows)
            out["pairs"][task] = {"pairs": args.pairs, "sim_successes": sum(a["success"] for a, _ in rows),
                                  "stream_motion_successes": sum(s["success"] for _, s in rows), "sim_only": b,
                                  "stream_motion_only": c, "mcnemar_p": mcnemar_exact(b, c),
                                  "alarms": sum(s["alarms"] for _, s in rows)}
        print("| task | pairs | in-process | Stream Motion + Net F/T | discordant (sim only / SM only) | McNemar p | limit alarms |")
        print("|---|---|---|---|---|---|---|")
        for task, r in out["pairs"].items():
            print(f"| {task} | {r['pairs']} | {r['sim_successes']} | {r['stream_motion_successes']} | {r['sim_only']} / "
                  f"{r['stream_motion_only']} | {r['mcnemar_p']:.3f} | {r['alarms']} |")
    if args.trials:
        for d in [float(x) for x in args.delays.split(",")]:
            rows = [run_stream_motion(args.delay_task, 100 + i, d / 1000.0, overrides) for i in range(args.trials)]
            out["delay"][d] = {"trials": args.trials, "successes": sum(r["success"] for r in rows),
                               "peak_force_n_max": max(r["peak_force_n"] for r in rows),
                               "peak_force_n_median": sorted(r["peak_force_n"] for r in rows)[len(rows) // 2],
                               "stop_reasons": {k: sum(r["stop_reason"] == k for r in rows) for k in {r["stop_reason"] for r in rows}},
                               "alarms": sum(r["alarms"] for r in rows)}
        print(f"\n| delay (ms) | success ({args.delay_task}) | peak force median / max (N) | stop reasons |")
        print("|---|---|---|---|")
        for d, r in out["delay"].items():
            print(f"| {d:g} | {r['successes']}/{r['trials']} | {r['peak_force_n_median']:.1f} / {r['peak_force_n_max']:.1f} | "
                  f"{r['stop_reasons']} |")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2, default=str))


if __name__ == "__main__":
    main()
