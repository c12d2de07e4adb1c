"""`gac dataset info|verify|export`: recorded demonstration datasets."""

from __future__ import annotations

import json
from pathlib import Path

from gac_runtime.cli.common import EXIT_FAILED, EXIT_OK

NAME = "dataset"
HELP = "recorded demonstration datasets"
EXAMPLE = """examples:
  gac dataset info data/default        episodes, records, outcome of each
  gac dataset verify data/default      records, robot-seq gaps, incomplete episodes, CRC failures
  gac dataset export data/default --out default.npz
"""


def add_arguments(p) -> None:
    p.add_argument("action", choices=["info", "verify", "export"], help="what to do")
    p.add_argument("path", help="dataset directory (or one .gacrec file)")
    p.add_argument("--out", help="export: .npz path (default: PATH.npz)")
    p.add_argument("--success-only", action="store_true", help="export: successful episodes only")
    p.add_argument("--details", action="store_true", help="verify: per-episode details")


def run(args) -> int:
    from gac_runtime.data import dataset as D

    if args.action == "info":
        rep = D.verify(args.path)
        print(f"{args.path}: {rep['episodes']} episodes ({rep['successes']} successful, {rep['incomplete']} incomplete), "
              f"{rep['records']} records")
        for e in rep["details"]:
            if "error" in e:
                print(f"  {e['path']}: UNREADABLE: {e['error']}")
            else:
                status = ("success" if e["success"] else "failure") if e["complete"] else "INCOMPLETE"
                print(f"  {Path(e['path']).name}: {e['records']} records, {e['duration_s']:.2f} s, {status}")
        return EXIT_OK
    if args.action == "verify":
        rep = D.verify(args.path)
        head = {k: v for k, v in rep.items() if k != "details"}
        print(json.dumps(head | {"details": rep["details"]} if args.details else head, indent=2))
        return EXIT_OK if rep["unreadable"] == 0 and rep["bad_crc"] == 0 else EXIT_FAILED
    src = Path(args.path)
    out = args.out or (str(src.with_suffix(".npz")) if src.is_file() else str(src) + ".npz")
    rep = D.export_npz(args.path, out, success_only=args.success_only)
    print(f"exported {rep['episodes']} episodes, {rep['samples']} samples to {rep['out']}")
    return EXIT_OK
