"""Soak: many realtime episodes through a faulty link (default 200 episodes, 5 % loss, 0-3 ms jitter). Prints JSON.

`gac emulator` (realtime) <- FaultProxy -> `gac run --episodes N`: every episode ends in success or a named safe
fault, and no joint's commanded or executed velocity steps beyond its acceleration limit.
Target (issue: faults): >= 99 % success, every failure a named safe fault, zero steps beyond the limit.
Run: .venv/bin/python benchmarks/fault_soak.py [--episodes 200] [--loss 0.05] [--jitter-ms 3]
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gac_runtime.apps.faultproxy import FaultProxy, Faults
from gac_runtime.apps.procs import free_udp_port
from gac_runtime.control.stop import FAULT_REASONS


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--loss", type=float, default=0.05)
    ap.add_argument("--jitter-ms", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--link-timeout-ms", type=float, default=0.0,
                    help="runtime stale-state and emulator watchdog timeout (0: the configs' J519 80 ms)")
    args = ap.parse_args()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    tmp = Path(tempfile.mkdtemp(prefix="gac_soak_"))
    port = free_udp_port()
    cycles = ["--watchdog-cycles", str(int(round(args.link_timeout_ms / 8)))] if args.link_timeout_ms else []
    ticks = ["--stale-ticks", str(int(round(args.link_timeout_ms / 8)))] if args.link_timeout_ms else []
    emu = subprocess.Popen([sys.executable, "-m", "gac_runtime", "--log-level", "error", "emulator", "--mode", "realtime",
                            "--port", str(port), "--sessions", str(args.episodes), "--seed", str(args.seed),
                            "--summary-json", str(tmp / "emu.json"), *cycles], stdout=subprocess.PIPE, text=True, env=env)
    emu.stdout.readline()
    proxy = FaultProxy(("127.0.0.1", port), Faults(loss=args.loss, jitter_s=args.jitter_ms / 1000.0, seed=args.seed))
    proxy.start()
    t0 = time.monotonic()
    run = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "error", "run", "--port", str(proxy.address[1]),
                          "--episodes", str(args.episodes), "--quiet", "--no-gain-channel", "--summary-json", str(tmp / "run.json"),
                          *ticks],
                         capture_output=True, text=True, env=env)
    wall = time.monotonic() - t0
    time.sleep(1.0)
    emu.terminate()  # its session count may fall short of N when a last STOP was lost: it is stopped, not awaited
    emu.wait(timeout=30)
    proxy.stop()
    s = json.loads((tmp / "run.json").read_text())
    episodes = s.get("episodes", [s])
    reasons: dict = {}
    for e in episodes:
        reasons[e["stop_reason"]] = reasons.get(e["stop_reason"], 0) + 1
    c = json.loads((tmp / "emu.json").read_text())["controller"]
    shutil.rmtree(tmp, ignore_errors=True)  # the two summaries are read: nothing is left in /tmp
    ok = sum(e["success"] for e in episodes)
    unnamed = [r for r in reasons if r != "success" and r not in FAULT_REASONS]
    result = {
        "benchmark": "fault_soak", "episodes": len(episodes), "loss": args.loss, "jitter_ms": args.jitter_ms,
        "link_timeout_ms": args.link_timeout_ms or 80.0,
        "successes": ok, "success_percent": 100.0 * ok / max(1, len(episodes)), "stop_reasons": reasons,
        "failures_not_a_named_fault": unnamed, "runtime_returncode": run.returncode,
        "peak_commanded_accel_ratio": c["peak_accel_ratio"], "peak_executed_accel_ratio": c["peak_applied_accel_ratio"],
        "commands_beyond_limits": c["limit_violations"], "peak_commanded_jerk_ratio": c["peak_jerk_ratio"],
        "robot_sessions": c["sessions"], "proxy": dict(proxy.counts), "wall_s": wall,
        "target": ">= 99 % success, every failure a named safe fault, no velocity step beyond the acceleration limit",
    }
    result["meets_target"] = (result["success_percent"] >= 99.0 and not unnamed and c["peak_accel_ratio"] <= 1.0
                              and c["peak_applied_accel_ratio"] <= 1.0)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
