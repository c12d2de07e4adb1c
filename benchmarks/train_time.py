"""Training time at the paper's dataset size (300 episodes, ~450k samples). Prints JSON.

Uses a recorded dataset if given (--data DIR, tiled up to --samples), else synthetic (e_G, a) pairs from the
scripted expert's rules on e_G drawn around the goal: the cost of training depends on the sample count and
the network, not on where the samples came from. Target (issue: policy): under 5 minutes on this machine.
Run: .venv/bin/python benchmarks/train_time.py [--data DIR] [--samples N]
"""

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from gac_runtime.common import log
from gac_runtime.data.recorder import EpisodeRecorder
from gac_runtime.learning.train import TrainConfig, train


def synthetic(out: Path, samples: int, episodes: int = 300) -> None:
    from gac_runtime.apps.expert import ScriptedExpert
    from gac_runtime.core.mapping import PAPER_MAPPING

    rng = np.random.default_rng(0)
    expert = ScriptedExpert(seed=0)
    per = samples // episodes
    for e in range(episodes):
        rec = EpisodeRecorder(out / f"syn_{e:04d}.gacrec", {"task": "synthetic", "law": "gac", "mapping": PAPER_MAPPING.to_dict()})
        start = np.r_[rng.uniform(-0.05, 0.05, 2), -0.14, rng.uniform(-0.5, 0.5, 3)]
        for i in range(per):
            e_G = start * (1.0 - i / per) + rng.normal(0, 1e-4, 6)
            r = rec.row()
            r["e_G"] = e_G
            r["action"] = expert.action(e_G)
            rec.commit()
        rec.close({"success": True})


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data")
    ap.add_argument("--samples", type=int, default=450_000)
    args = ap.parse_args()
    log.configure("error")
    with tempfile.TemporaryDirectory(prefix="gac_bench_train_") as tmp:
        _measure(args, Path(tmp))


def _measure(args: argparse.Namespace, tmp: Path) -> None:
    if args.data:
        data = [args.data]
    else:
        synthetic(tmp / "data", args.samples)
        data = [tmp / "data"]
    t0 = time.monotonic()
    s = train(data, tmp / "p.pt", TrainConfig(), progress=False)
    wall = time.monotonic() - t0
    print(json.dumps({"benchmark": "train_time", "samples": s["samples"], "episodes": s["episodes"], "epochs": s["epochs"],
                      "wall_s": wall, "s_per_epoch": wall / s["epochs"], "target_s": 300.0, "meets_target": wall < 300.0,
                      "best_val_loss": s["best_val_loss"]}, indent=2))


if __name__ == "__main__":
    main()
