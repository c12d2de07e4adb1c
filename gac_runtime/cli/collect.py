"""`gac collect`: expert demonstrations in parallel workers (lockstep emulator + recording runtime + expert each)."""

from __future__ import annotations

import sys

from gac_runtime.cli.common import (EXIT_FAULT, EXIT_OK, backend_args, check_tasks, positive_float, positive_int,
                                    robot_choice, write_json)

NAME = "collect"
HELP = "collect expert demonstrations: lockstep emulators, recording runtimes"
EXAMPLE = """examples:
  gac collect --task default --episodes 300 --workers 2 --out data/default --summary-json collect.json
  gac collect --task default --episodes 3000 --workers 20 --out data/big --backend ray --address 10.0.0.5:6379
"""


def add_arguments(p) -> None:
    p.add_argument("--task", default="default", help="task name or YAML path")
    p.add_argument("--episodes", type=positive_int, default=10, help="episodes in all")
    p.add_argument("--workers", type=positive_int, default=2, help="parallel workers (three processes each)")
    p.add_argument("--out", required=True, help="dataset directory")
    p.add_argument("--seed", type=int, default=0, help="worker w uses seed + 1000 w")
    p.add_argument("--law", choices=["gac", "cac", "gic", "cic"], help="the law (default: the runtime config's); gic / cic: the "
                   "torque laws on the in-process torque-driven arm, 2 ms unless --period")
    p.add_argument("--period", type=positive_float, metavar="S", help="control period and robot cycle, s (default: the config's)")
    p.add_argument("--config", metavar="PATH", help="runtime config (default: the shipped runtime.yaml)")
    robot_choice(p)
    p.add_argument("--continue", dest="resume", action="store_true",
                   help="add to a dataset folder that has episodes, with seeds after the ones it used")
    p.add_argument("--summary-json", metavar="PATH", help="write the collection summary as JSON")
    backend_args(p)


def run(args) -> int:
    from gac_runtime.apps.collect import TORQUE_LAWS, collect
    from gac_runtime.cli.common import shipped
    from gac_runtime.runtime.config import TORQUE_PERIOD_S, load_run_config, torque_overrides

    check_tasks([args.task])
    # a bad runtime config is one line here, not an error in every worker; checked as the workers run it (a torque law:
    # on the in-process arm, whose ceilings are a study's)
    load_run_config(args.config, torque_overrides(args.period or TORQUE_PERIOD_S) if args.law in TORQUE_LAWS else {})
    s = collect(args.task, args.episodes, args.workers, args.out, args.seed, str(shipped(args.config, "runtime.yaml")),
                args.law, args.period, resume=args.resume, backend=args.backend, address=args.address, robot=args.robot)
    write_json(args.summary_json, s)
    print(f"collected {s['episodes']} episodes ({s['successes']} successful, {s['incomplete']} incomplete), "
          f"{s['samples']} samples in {s['wall_time_s']:.1f} s with {s['workers']} workers -> {s['out']}")
    if s.get("worker_errors"):
        for w, err in s["worker_errors"].items():
            print(f"worker {w} failed:\n{err}", file=sys.stderr)
        return EXIT_FAULT
    return EXIT_OK
