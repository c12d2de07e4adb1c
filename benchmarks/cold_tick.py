"""What the idle part of a period costs the tick, and what the rehearsal buys back, without sockets. Prints JSON.

The tight loop of tick_full.py (``Runtime`` over recorded states, tests/data/replay, the joint limiter of a real link),
with before each state: nothing (back to back), a sleep of ``--sleep-ms`` (the idle part of an 8 ms period), and the
sleep followed by 1 or ``--many`` rehearsals (``loop.rehearse_s``: the compiled tick's call on copies of its state, then
the send path; the ReplayRobot runs them as a link waiting for its status does), and the same idle time spent
spinning on the clock instead of sleeping (the CPU never idles, nothing of the tick runs: whatever else evicts the
tick's code from the caches shows here, a sleep's own cost does not). One process on one CPU.
Run: .venv/bin/python benchmarks/cold_tick.py [--episodes 4] [--sleep-ms 7] [--many 40] [--cpu 1]
"""

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from gac_runtime.common import log
from gac_runtime.model.registry import get_robot
from gac_runtime.robots.replay import ReplayRobot
from gac_runtime.runtime import Runtime, load_run_config

REPLAY = Path(__file__).resolve().parent.parent / "tests" / "data" / "replay"


class IdleReplay(ReplayRobot):
    """A replay whose reads first sleep (the idle part of a period), then rehearse as the base class does."""

    def __init__(self, *a, idle_s: float = 0.0, spin: bool = False, **kw):
        super().__init__(*a, **kw)
        self.idle_s, self.spin = idle_s, spin

    def _read_state(self, timeout_s=0.0, due_ns=None, spin_s=0.0003):
        if self.idle_s and self.spin:
            end = time.perf_counter() + self.idle_s
            while time.perf_counter() < end:
                pass
        elif self.idle_s:
            time.sleep(self.idle_s)
        return super()._read_state(timeout_s, due_ns, spin_s)


def case(law: str, episodes: int, idle_s: float, rehearsals: int, spin: bool = False) -> dict:
    rec = dict(np.load(REPLAY / f"default_{law}.npz"))
    cfg = load_run_config(task="default", overrides={"controller.law": law, "loop.pacing": "robot",
                                                     "gain_channel.enabled": False})
    desc = get_robot(cfg.robot.model)
    qdot_max = np.array(desc.qdot_max) * cfg.controller.joint_speed_scale
    walls, p99s, sections = [], [], {}
    for _ in range(episodes):
        robot = IdleReplay(qdot_max, rec, keep=False, limits=desc.joint_limits(cfg.controller.joint_speed_scale),
                           dt=cfg.controller.period_s, rehearsals=rehearsals, idle_s=idle_s, spin=spin)
        s = Runtime(cfg, robot).run()
        walls.append(s.tick_compute_us["p50"])
        p99s.append(s.tick_compute_us["p99"])
        for k, v in s.sections_us.items():
            sections.setdefault(k, []).append(v["p50"])
    return {"idle_ms": idle_s * 1e3, "idle": "spin" if spin else "sleep", "rehearsals_per_state": rehearsals, "tick_p50_us": round(float(np.median(walls)), 1),
            "tick_p99_us": round(float(np.median(p99s)), 1),
            "sections_p50_us": {k: round(float(np.median(v)), 1) for k, v in sections.items()}}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--sleep-ms", type=float, default=7.0)
    ap.add_argument("--many", type=int, default=40)
    ap.add_argument("--law", default="gac")
    ap.add_argument("--cpu", type=int, default=1, help="pin to this CPU (-1: do not pin)")
    args = ap.parse_args()
    log.configure("error")
    if args.cpu >= 0 and hasattr(os, "sched_setaffinity") and args.cpu < (os.cpu_count() or 1):
        os.sched_setaffinity(0, {args.cpu})
    idle = args.sleep_ms * 1e-3
    cases = [(0.0, 0, False), (0.0, args.many, False), (idle, 0, False), (idle, 1, False), (idle, args.many, False),
             (idle, 0, True)]
    out = {"benchmark": "cold_tick", "law": args.law, "cpus": os.cpu_count(), "load_1min": os.getloadavg()[0],
           "cases": [case(args.law, args.episodes, i, r, sp) for i, r, sp in cases]}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
