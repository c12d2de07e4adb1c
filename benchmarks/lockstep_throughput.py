"""Emulator lockstep throughput: cycles per second and real-time factor at the 8 ms cycle. Prints JSON.

- udp: `gac emulator --mode lockstep` as a subprocess, a GacRobot client answering each status at once
  (zero-velocity-ish commands, the arm moving in free space): the emulator + protocol + loopback path; both ends
  sleeping in select() between packets (the default), and both polling (`--spin`, `link.gac.spin_s`). Best of 3.
- in_process: the EmulatedController alone (physics, servo, safety, F/T), no sockets, against the bound: the same
  number of mj_steps alone (issue 13: the controller at >= 50 % of it; issue 27: >= 70 %); and ``advance``, the cycle
  without its STATUS built, as the in-process link and the FCI, RTDE and J519 front ends run it.
Targets: 20x real time or faster at the 8 ms cycle (the runtime issue); issue 13: UDP >= 5 734 cycles/s.
Run: .venv/bin/python benchmarks/lockstep_throughput.py [--cycles N] [--in-process-only]
"""

import argparse
import json
import subprocess
import sys
import time

import numpy as np

from gac_runtime.emulator.controller import EmulatedController
from gac_runtime.apps.procs import free_udp_port
from gac_runtime.robots import LRMATE200ID7L as robot
from gac_runtime.robots.gac import GacRobot, GacRobotConfig
from gac_runtime.control.task import load_task
from gac_runtime.transport.protocol import Command, CommandFlags

CYCLE = 0.008


def udp(cycles: int, spin_s: float = 0.0) -> dict:
    port = free_udp_port()
    emu = subprocess.Popen([sys.executable, "-m", "gac_runtime.cli", "--log-level", "error", "emulator", "--mode", "lockstep",
                            "--port", str(port), "--sessions", "1", "--spin", str(spin_s)],
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:  # the emulator never outlives the measurement
        emu.stdout.readline()
        r = GacRobot(np.array(robot.qdot_max), GacRobotConfig(robot_port=port, connect_timeout_s=10, spin_s=spin_s))
        s = r.connect()
        qdot = np.array([0.05, 0, 0, 0, 0, 0])
        t0 = time.perf_counter()
        for i in range(cycles):
            r.send_velocity(s.seq, qdot if (i // 200) % 2 == 0 else -qdot)
            s = r.read_state(1.0)
            if s is None:
                raise RuntimeError(f"no status after cycle {i}")
        wall = time.perf_counter() - t0
        r.stop()
        r.disconnect()
        emu.wait(timeout=10)
    finally:
        if emu.poll() is None:
            emu.kill()
            emu.wait()
    return {"cycles": cycles, "spin_s": spin_s, "wall_s": wall, "cycles_per_s": cycles / wall,
            "real_time_factor": cycles * CYCLE / wall}


def in_process(cycles: int, repeats: int = 5) -> dict:
    """The controller alone, best of ``repeats``; beside it the bound: the same cycles' mj_steps and nothing else."""
    import mujoco

    c = EmulatedController(robot, task=load_task("default"))
    n_sub = int(round(CYCLE / c.physics.model.opt.timestep))
    wall = bound = cpu = cpu_bound = adv = float("inf")
    for _ in range(repeats):
        s = c.start_session()
        t0, c0 = time.perf_counter(), time.thread_time()
        for i in range(cycles):
            s = c.cycle(Command(s.seq, CommandFlags(0), (0.05 if (i // 200) % 2 == 0 else -0.05, 0, 0, 0, 0, 0)))
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.thread_time() - c0)
        # advance: the cycle without its STATUS, as the in-process link and the FCI, RTDE and J519 front ends run it
        c.start_session()
        t0 = time.perf_counter()
        for i in range(cycles):
            c.advance(Command(c.seq, CommandFlags(0), (0.05 if (i // 200) % 2 == 0 else -0.05, 0, 0, 0, 0, 0)))
        adv = min(adv, time.perf_counter() - t0)
        m, d = c.physics.model, c.physics.data
        t0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(cycles):
            mujoco.mj_step(m, d, nstep=n_sub)
        bound, cpu_bound = min(bound, time.perf_counter() - t0), min(cpu_bound, time.thread_time() - c0)
    # thread CPU time beside the wall time: on a shared VM the hypervisor's and other processes' share shows as the gap
    return {"cycles": cycles, "wall_s": wall, "cycles_per_s": cycles / wall, "real_time_factor": cycles * CYCLE / wall,
            "cycle_us": wall / cycles * 1e6, "mj_step_bound_us": bound / cycles * 1e6, "share_of_bound": bound / wall,
            "cycle_cpu_us": cpu / cycles * 1e6, "mj_step_bound_cpu_us": cpu_bound / cycles * 1e6,
            "share_of_bound_cpu": cpu_bound / cpu, "advance_cycle_us": adv / cycles * 1e6, "advance_share_of_bound": bound / adv,
            "target_share": 0.7}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cycles", type=int, default=5000)
    ap.add_argument("--spin", type=float, default=0.0002,
                    help="the polling run's spin, s, on both ends (emulator --spin, link.gac.spin_s)")
    ap.add_argument("--repeats", type=int, default=3, help="UDP runs per setting, best kept")
    ap.add_argument("--in-process-only", action="store_true", help="only the in-process controller against its bound")
    args = ap.parse_args()
    from gac_runtime.common import log

    log.configure("error")
    if args.in_process_only:
        print(json.dumps({"benchmark": "lockstep_throughput", "cycle_s": CYCLE, "in_process": in_process(args.cycles)}, indent=2))
        return
    runs = {"sleeping": [udp(args.cycles) for _ in range(args.repeats)],
            "polling": [udp(args.cycles, args.spin) for _ in range(args.repeats)]}
    best = {k: max(v, key=lambda r: r["cycles_per_s"]) for k, v in runs.items()}
    out = {"benchmark": "lockstep_throughput", "cycle_s": CYCLE, "target_real_time_factor": 20.0,
           "target_udp_cycles_per_s": 5734,  # issue 13: 2x the 2 867 measured when it was filed
           "udp": best["sleeping"], "udp_polling": best["polling"],
           "udp_all_runs_cycles_per_s": {k: [round(r["cycles_per_s"]) for r in v] for k, v in runs.items()},
           "in_process": in_process(args.cycles)}
    out["meets_target"] = out["udp"]["real_time_factor"] >= 20.0
    out["meets_udp_target"] = out["udp_polling"]["cycles_per_s"] >= 5734
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
