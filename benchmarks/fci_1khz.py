"""The FR3's 1 kHz loop over FCI: `gac run --link franka` (pylibfranka) against `gac emulator --robot fr3 --protocol fci`
(realtime: the robot is the clock, 20 missed commands in a row are its reflex, as on a real FR3). Prints JSON.

Episodes back to back (each a connection and a motion, GAC through the joint-velocity generator or GIC in torque mode)
until ``--seconds`` of streaming: the robot's own count of the commands that came in time (valid over valid + missed,
its command success rate), its reflexes, and the runtime's tick compute and reply (readOnce's return to writeOnce)
percentiles; beside them, in the same run, this host's spin-loop baseline (the time a loop that does nothing but read
the clock sees taken away: > 0.2 ms gaps) before and after.
Targets (issue 26 item 7, issue 27): commands in time >= 99.5 % (>= 99.9 % compiled), 0 reflexes.
Run: .venv/bin/python benchmarks/fci_1khz.py [--seconds 300] [--law gac|gic]
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gac_runtime.apps.procs import free_loopback_host, gac_command

sys.path.insert(0, str(Path(__file__).resolve().parent))
from loop_lateness import preemption as spin_baseline  # noqa: E402 (the same baseline, one home)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=300.0, help="streaming time to reach (episodes back to back)")
    ap.add_argument("--law", default="gac", choices=["gac", "gic"])
    args = ap.parse_args()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    before = spin_baseline(5.0)
    host = free_loopback_host(1337)
    with tempfile.TemporaryDirectory() as tmp:
        emu_json, run_json = Path(tmp) / "emu.json", Path(tmp) / "run.json"
        emu = subprocess.Popen(gac_command("--log-level", "error", "emulator", "--robot", "fr3", "--protocol", "fci",
                                           "--host", host, "--mode", "realtime", "--summary-json", str(emu_json)),
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
        emu.stdout.readline()  # bound
        t0 = time.monotonic()
        episodes, summaries = 0, []
        while time.monotonic() - t0 < args.seconds:
            subprocess.run(gac_command("--log-level", "error", "run", "--robot", "fr3", "--link", "franka", "--host",
                                           host, "--period", "0.001", "--law", args.law, "--no-gain-channel", "--quiet",
                                           "--set", "link.franka.recover=true",  # a reflex is counted, then cleared
                                           "--summary-json", str(run_json)),
                               capture_output=True, text=True, env=env, timeout=120)
            episodes += 1
            if run_json.exists():
                summaries.append(json.loads(run_json.read_text()))
                run_json.unlink()
        emu.terminate()
        emu.wait(timeout=20)
        e = json.loads(emu_json.read_text())
    after = spin_baseline(5.0)
    f = e["fci"]
    taken = f["commands_valid"] / max(1, f["commands_valid"] + f["cycles_missed"])
    stop_reasons: dict[str, int] = {}
    for s in summaries:
        stop_reasons[s["stop_reason"]] = stop_reasons.get(s["stop_reason"], 0) + 1

    peaks = [s["peak_force_n"] for s in summaries if s.get("peak_force_n") is not None]

    def pooled(key: str, q: str) -> float:
        v = [s[key][q] for s in summaries if s.get(key)]
        return round(float(np.median(v)), 1) if v else float("nan")

    out = {
        "benchmark": "fci_1khz", "target": "commands in time >= 99.5 %, 0 reflexes", "law": args.law,
        "date": time.strftime("%Y-%m-%d %H:%M", time.gmtime()), "host": platform.node(), "cpus": os.cpu_count(),
        "python": sys.version.split()[0], "streaming_s": round(time.monotonic() - t0, 1), "episodes": episodes,
        "stop_reasons": stop_reasons, "robot": {"cycles": f["cycles"], "commands_valid": f["commands_valid"],
                                                "cycles_missed": f["cycles_missed"], "commands_stale": f["commands_stale"],
                                                # of them, in a motion's first 100 cycles (a start-up cost, not the loop's)
                                                "cycles_missed_at_start": f.get("cycles_missed_at_start"),
                                                "commands_in_time_percent": round(100.0 * taken, 3),
                                                "cycles_late": f.get("cycles_late"),  # the emulator behind its own clock
                                                "reflexes": e["reflexes_by_error"]},
        "runtime_median_of_episodes_us": {"tick_p50": pooled("tick_compute_us", "p50"),
                                          "tick_p99": pooled("tick_compute_us", "p99"),
                                          "reply_p50": pooled("reply_us", "p50"), "reply_p99": pooled("reply_us", "p99")},
        # how hard the contacts pressed (the runtime's F/T), beside the robot's collision thresholds
        "peak_force_n": {"p50": round(float(np.median(peaks)), 1), "max": round(float(np.max(peaks)), 1)} if peaks else None,
        "spin_baseline_before": before, "spin_baseline_after": after,
    }
    out["meets_target"] = taken >= 0.995 and not e["reflexes_by_error"]
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
