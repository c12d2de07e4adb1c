"""`gac train`: behaviour cloning of the gain schedule from recorded demonstrations."""

from __future__ import annotations

import sys
from pathlib import Path

from gac_runtime.cli.common import EXIT_OK, nonneg_int, positive_float, positive_int, write_json

NAME = "train"
HELP = "behaviour cloning of the gain schedule from recorded demonstrations"
EXAMPLE = """example:
  gac train --data data/default --input gcev --out gac_gcev.pt     (loss curves: gac_gcev.png)
"""


def add_arguments(p) -> None:
    p.add_argument("--data", action="append", required=True, metavar="DIR", help="dataset directory (repeatable)")
    p.add_argument("--input", choices=["gcev", "cev"], default="gcev", help="policy input: e_G (gcev) or e_C (cev)")
    p.add_argument("--out", required=True, help="checkpoint path (.pt)")
    p.add_argument("--hidden", type=positive_int, nargs="+", default=[128, 128, 128], help="hidden layer widths")
    p.add_argument("--lr", type=positive_float, default=1e-3, help="Adam learning rate")
    p.add_argument("--batch", type=positive_int, default=1024, help="batch size")
    p.add_argument("--epochs", type=positive_int, default=200, help="at most this many (early stopping)")
    p.add_argument("--patience", type=nonneg_int, default=15, help="stop after this many epochs without a better validation loss")
    p.add_argument("--seed", type=int, default=0, help="seed of the split, the initialization and the batches")
    p.add_argument("--all-episodes", action="store_true", help="train on failed episodes too")
    p.add_argument("--label", choices=["commanded", "applied"], default="commanded",
                   help="the label: the gain source's commanded action, or h^-1 of the applied (slewed) gains [default: commanded]")
    p.add_argument("--pairing", choices=["same", "next"], default="same",
                   help="same: (observation t, action t); next: (observation t+1, action t), as the paper's code [default: same]")
    p.add_argument("--plot", help="loss curves PNG (default: OUT with .png)")
    p.add_argument("--summary-json", metavar="PATH", help="write the training summary as JSON")


def run(args) -> int:
    from gac_runtime.learning.train import TrainConfig, train

    cfg = TrainConfig(input=args.input, hidden=tuple(args.hidden), lr=args.lr, batch=args.batch, max_epochs=args.epochs,
                      patience=args.patience, seed=args.seed, success_only=not args.all_episodes, label=args.label,
                      pairing=args.pairing)
    plot = args.plot or str(Path(args.out).with_suffix(".png"))
    s = train(args.data, args.out, cfg, plot=plot)
    write_json(args.summary_json, s)
    print(f"trained {s['law'].upper()}+{'GCEV' if s['input'] == 'gcev' else 'CEV'} on {s['episodes']} episodes "
          f"({s['samples']} samples): validation MSE {s['initial_val_loss']:.4g} -> {s['best_val_loss']:.4g} "
          f"(best epoch {s['best_epoch']} of {s['epochs']}), {s['wall_time_s']:.1f} s -> {s['checkpoint']}, curves {plot}")
    if s["interrupted"]:
        print(f"gac train: interrupted after epoch {s['epochs'] - 1}: {s['checkpoint']} holds the best so far",
              file=sys.stderr)
        return 130
    return EXIT_OK
