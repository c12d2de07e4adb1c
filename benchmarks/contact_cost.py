"""What the paper tasks' contact costs the emulator, and what it buys: per emulator cycle (the whole cycle: command
check, servo, mj_steps, F/T, penetration probe) in expert insertions, with the shipped contact (stiff walls on a
compliant mount at the task's physics step: 0.5 ms on the hardware tasks, 0.125 ms on the torque-driven ones), the
previous one (solref 5 ms, rigid fixture, 1 ms step) and MuJoCo's default;
beside it the deepest the peg sank into the walls. On the 0.05 mm hole with the admittance expert at 8 ms, on the
0.5 mm hole with a +-1 mm hole-pose error, and in torque mode (the paper's GIC at 2 ms, force stops dropped) on
paper_train. Prints JSON.

Issue 11 (item 4): interpenetration below half the clearance at 0.05 mm and a tenth of it at 0.5 mm, measured, and
its cost in emulator speed.
Run: .venv/bin/python benchmarks/contact_cost.py [--episodes N] [--torque-tasks paper_default,paper_case1,...]
     [--case NAME ...] [--hole-set mount.mass_kg=0.5 --hole-set contact.solref=[0.002,1] ...] (a variant of the
     shipped contact, as docs/contact.md's alternatives were measured)
"""

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from gac_runtime.apps.expert import ExpertSchedule, ScriptedExpert
from gac_runtime.common import log
from gac_runtime.apps.reproduce import TABLE1, table_overrides
from gac_runtime.control.task import ContactConfig, MountConfig, PoseErrorConfig, Task, load_task
from gac_runtime.core.mapping import PAPER_MAPPING
from gac_runtime.runtime import Runtime, load_run_config, make_robot
from gac_runtime.runtime.config import torque_overrides


TORQUE = {**torque_overrides(), "controller.law": "gic", **table_overrides(TABLE1)}  # Table I's torque-driven runs


def run(task: Task, seeds, overrides=None) -> dict:
    cycle_s, pen, ok = [], [], 0
    for seed in seeds:
        cfg = load_run_config(overrides={"gain_channel.enabled": False, "loop.pacing": "robot", "link.kind": "sim",
                                         "link.sim.seed": seed, "episode.seed": seed, **(overrides or {})})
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
    return {"episodes": len(seeds), "successes": ok, "physics_step_s": ctl.physics_step_s, "cycles": int(c.size),
            "cycle_us_p50": round(float(np.percentile(c, 50)), 1),
            "cycle_us_mean": round(float(c.mean()), 1), "cycle_us_p99": round(float(np.percentile(c, 99)), 1),
            "peak_penetration_mm": [round(p * 1e3, 4) for p in pen], "peak_penetration_mm_max": round(max(pen) * 1e3, 4),
            "peak_penetration_mm_median": round(float(np.median(pen)) * 1e3, 4)}


CASES = {  # (task, hole overrides, seeds (None: --episodes), run overrides, the bound in mm)
    "hw_0.05mm_admittance": ("paper_hw_default", {}, None, None, 0.025),
    "0.5mm_hole_error_1mm_admittance": ("paper_default", {"pose_error": PoseErrorConfig((0.001, 0.001, 0.0))}, (1, 2, 4),
                                        None, 0.05),  # the three draws beyond the 0.5 mm clearance
    "0.5mm_train_torque_gic": ("paper_train", {}, None, TORQUE, 0.05),
}


def _hole_set(items: list[str]):
    """--hole-set KEY=VALUE items as a function of a task name giving replace() arguments for its hole config."""
    import yaml

    sets = []
    for item in items:
        key, _, value = item.partition("=")
        part, _, field = key.partition(".")
        if part not in ("contact", "mount") or not field or not value:
            raise SystemExit(f"--hole-set {item!r}: expected contact.FIELD=VALUE or mount.FIELD=VALUE")
        v = yaml.safe_load(value)
        sets.append((part, field, tuple(float(x) for x in v) if isinstance(v, list) else float(v)))

    def for_task(name: str) -> dict:
        hole = load_task(name).cfg.hole
        parts = {"contact": hole.contact, "mount": hole.mount}
        for part, field, v in sets:
            parts[part] = replace(parts[part], **{field: v})
        return parts if sets else {}

    return for_task


def _variant(name: str, which: str, **hole) -> Task:
    t = load_task(name)
    if which == "previous":
        hole = {"contact": ContactConfig(solref=(0.005, 1.0), solimp=t.cfg.hole.contact.solimp), "mount": MountConfig(), **hole}
    elif which == "mujoco_default":
        hole = {"contact": ContactConfig(), "mount": MountConfig(), **hole}
    return Task(replace(t.cfg, hole=replace(t.cfg.hole, **hole)))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=12)
    ap.add_argument("--torque-tasks", default="", help="also these tasks (comma-separated), shipped contact, torque-driven GIC")
    ap.add_argument("--case", action="append", choices=list(CASES), help="only these cases (default: all)")
    ap.add_argument("--hole-set", action="append", default=[], metavar="KEY=VALUE",
                    help="a variant of the shipped contact: KEY under the task's hole: (contact.solref, "
                         "contact.physics_step_s, mount.mass_kg, mount.stiffness_n_m), VALUE in YAML")
    args = ap.parse_args()
    log.configure("error")
    variant = _hole_set(args.hole_set)
    out = {"hole_set": args.hole_set} if args.hole_set else {}
    for case in args.case or CASES:
        name, hole, seeds, ov, bound = CASES[case]
        seeds = seeds if seeds is not None else range(args.episodes)
        out[case] = {"task": name, "target_penetration_below_mm": bound}
        for which in ("shipped", "previous", "mujoco_default"):
            out[case][which] = run(_variant(name, which, **hole, **(variant(name) if which == "shipped" else {})),
                                   list(seeds), ov)
        out[case]["cost_ratio_mean_vs_previous"] = round(out[case]["shipped"]["cycle_us_mean"] / out[case]["previous"]["cycle_us_mean"], 3)
        out[case]["bound_met"] = out[case]["shipped"]["peak_penetration_mm_max"] < bound
    for name in filter(None, args.torque_tasks.split(",")):
        out[f"{name}_torque_gic_shipped"] = run(load_task(name), list(range(args.episodes)), TORQUE)
    out["shipped_contact"] = {}
    for name in ("paper_hw_default", "paper_train"):  # the hardware tasks' and the torque-driven tasks'
        t = load_task(name).cfg.hole
        out["shipped_contact"][name] = {"solref": list(t.contact.solref), "solimp": list(t.contact.solimp),
                                        "physics_step_s": t.contact.physics_step_s,
                                        "mount_stiffness_n_m": list(t.mount.stiffness_n_m), "mount_mass_kg": t.mount.mass_kg}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
