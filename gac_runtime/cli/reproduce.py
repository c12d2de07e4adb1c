"""`gac reproduce table1`: the paper's Table I as the paper ran it, beside the paper's numbers."""

from __future__ import annotations

from gac_runtime.cli.common import EXIT_OK, backend_args, positive_float, positive_int

NAME = "reproduce"
HELP = "reproduce a table of the paper (collect, train, evaluate) beside its numbers"
EXAMPLE = """examples:
  gac reproduce table1 --out runs/table1                 the full size: 375 demonstrations per law, 100 trials per cell
  gac reproduce table1 --scale 0.1 --out runs/table1_s   a tenth of it (a few minutes)
"""


def add_arguments(p) -> None:
    p.add_argument("table", choices=["table1"], help="table1: GIC/CIC torque laws at 500 Hz, trained on default, "
                                                     "evaluated on default and cases 1-3")
    p.add_argument("--out", default="runs/table1", help="folder for data, checkpoints, table1.md/.json/.png; "
                                                        "what it holds already is reused")
    p.add_argument("--scale", type=positive_float, default=1.0, help="fraction of the paper's size, (0, 1]")
    p.add_argument("--workers", type=positive_int, default=2, help="parallel workers")
    p.add_argument("--seed", type=int, default=0, help="seeds the demonstrations' starts and the training")
    backend_args(p)


def run(args) -> int:
    from gac_runtime.apps import reproduce as R

    s = R.table1(args.out, args.scale, args.workers, args.seed, backend=args.backend, address=args.address)
    print(R.markdown(s))
    print(f"wall time {s['wall_time_s']:.0f} s; {args.out}/table1.md, table1.json, table1.png")
    return EXIT_OK
