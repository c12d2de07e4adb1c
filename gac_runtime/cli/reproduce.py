"""`gac reproduce table1|table2|table3|fr3|ur5e`: a table of the paper as the paper ran it, beside the paper's numbers;
fr3: Table I's protocol on the Franka FR3; ur5e: the admittance transfer study on the UR5e."""

from __future__ import annotations

from gac_runtime.cli.common import EXIT_OK, backend_args, positive_float, positive_int

NAME = "reproduce"
HELP = "reproduce a table of the paper (collect, train, evaluate) beside its numbers"
EXAMPLE = """examples:
  gac reproduce table1 --out runs/table1                 the full size: 375 demonstrations per law, 100 trials per cell
  gac reproduce table1 --scale 0.1 --out runs/table1_s   a tenth of it (a few minutes)
  gac reproduce table2 --out runs/table1                 Table II beside Table I (reuses its default data and GIC+GCEV)
  gac reproduce table2 --epochs 40 --out runs/table1     each policy trained for at most the paper's 40 epochs
  gac reproduce table3 --out runs/table3                 the hardware protocol: 75 demonstrations, 10 trials per case
  gac reproduce table1 --hole-error-mm 0.5 --out runs/t1e  every hole within +-0.5 mm of where the controller is told
  gac reproduce fr3 --scale 0.3 --out runs/fr3           Table I's protocol on the FR3 (torque at 1 kHz), 30 trials per cell
  gac reproduce ur5e --out runs/ur5e                     the admittance transfer study on the UR5e: 300 demonstrations
                                                         per law, 50 trials per cell on the default and 3 tilted holes
"""


def add_arguments(p) -> None:
    p.add_argument("table", choices=["table1", "table2", "table3", "fr3", "ur5e"],
                   help="table1: GIC/CIC torque laws at 500 Hz, trained on the paper's default, evaluated on its default "
                   "and cases 1-3; table2: GIC+GCEV trained on the default against GIC+CEV trained on tilts in +-90 deg, "
                   "tested in and out of that range; table3: the hardware protocol (admittance at 8 ms, 0.05 mm "
                   "clearance, 60 s) on its default and two tilted holes; fr3: table1's protocol on the Franka FR3, "
                   "torque at 1 kHz; ur5e: the admittance transfer study on the UR5e at 2 ms (neither in the paper)")
    p.add_argument("--out", help="folder for data, checkpoints, TABLE.md/.json/.png (default runs/TABLE); "
                                 "what it holds already is reused")
    p.add_argument("--hole-error-mm", type=float, default=0.0, help="a calibration error: each hole within +-MM (x, y) "
                                                                     "of where the controller is told, drawn per episode")
    p.add_argument("--tasks", type=lambda v: tuple(t.strip() for t in v.split(",") if t.strip()), default=None,
                   metavar="T1,T2", help="evaluate on these of the table's tasks only (default: all; not table2)")
    p.add_argument("--scale", type=positive_float, default=1.0, help="fraction of the paper's size, (0, 1]")
    p.add_argument("--workers", type=positive_int, default=2, help="parallel workers")
    p.add_argument("--seed", type=int, default=0, help="seeds the demonstrations' starts and the training")
    p.add_argument("--epochs", type=positive_int, default=None, metavar="N",
                   help="train each policy for at most N epochs (the paper: 40); default: early stopping, at most 200")
    backend_args(p)


def run(args) -> int:
    from gac_runtime.apps import reproduce as R
    from gac_runtime.common.errors import UsageError

    out = args.out or f"runs/{args.table}"
    kw = dict(backend=args.backend, address=args.address, hole_error_m=args.hole_error_mm * 1e-3, max_epochs=args.epochs)
    if args.table == "table2":
        if args.tasks is not None:
            raise UsageError("--tasks: table2 tests one tilt per trial in two ranges, not named tasks "
                             "(--tasks is for table1, table3, fr3, ur5e)")
        s = R.table2(out, args.scale, args.workers, args.seed, **kw)
    else:
        s = R.reproduce(args.table, out, args.scale, args.workers, args.seed, tasks=args.tasks, **kw)
    print(R.markdown(s))
    print(f"wall time {s['wall_time_s']:.0f} s; {out}/{args.table}.md, {args.table}.json, {args.table}.png")
    return EXIT_OK
