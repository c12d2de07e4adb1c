"""`gac train`: behaviour cloning of the gain schedule, a = mu(s), from recorded demonstrations.

Inputs s: e_G (GCEV) or e_C (CEV) of a tick; targets: the action a = h^-1(gains applied) of the *same* tick
(the paper's public code pairs the action of tick t with the state of tick t+1; this does not).
MLP 6 -> [128] x 3 -> 6 (ReLU, tanh), MSE, Adam with exponential learning-rate decay, batch 1024, 90/10
split by episode, early stopping on validation loss, seeded.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from gac_runtime.data.dataset import Dataset, DatasetError, split_episodes
from gac_runtime.core.mapping import ActionMapping
from gac_runtime.common.log import get_logger
from gac_runtime.learning.policy import INPUTS, build_mlp, save_checkpoint

log = get_logger(__name__)


LABELS = ("commanded", "applied")
PAIRINGS = ("same", "next")


@dataclass(frozen=True)
class TrainConfig:
    input: str = "gcev"
    hidden: tuple[int, ...] = (128, 128, 128)
    lr: float = 1e-3
    lr_decay: float = 0.99  # ExponentialLR gamma, per epoch
    batch: int = 1024
    max_epochs: int = 200
    patience: int = 15  # epochs without a better validation loss before stopping
    val_fraction: float = 0.1
    seed: int = 0
    success_only: bool = True
    # standardize inputs with the training set's mean/std (kept in the checkpoint). Off, as in the paper:
    # measured on the 300-episode default set, it lowered GAC+GCEV success (default 96 -> 88 %, case2 90 -> 82 %)
    normalize: bool = False
    # the label: "commanded" (what the gain source asked: the paper's code stores the expert's action as commanded) or
    # "applied" (h^-1 of the clamped, slewed gains: the slew filters the expert's N(0, 0.05^2) noise, for study)
    label: str = "commanded"
    # "same": (observation t, action t); "next": (observation t+1, action t), the pairing of the paper's code
    pairing: str = "same"

    def __post_init__(self):
        if self.label not in LABELS:
            raise ValueError(f"label: expected one of {LABELS}, got {self.label!r}")
        if self.pairing not in PAIRINGS:
            raise ValueError(f"pairing: expected one of {PAIRINGS}, got {self.pairing!r}")


def load_training_data(roots, input_kind: str, success_only: bool = True, label: str = "commanded", pairing: str = "same"):
    """Per-episode inputs X (e_G or e_C) and labels Y (the action, clipped to [-1, 1]), paired as ``pairing`` says."""
    if input_kind not in INPUTS:
        raise ValueError(f"input: expected one of {INPUTS}, got {input_kind!r}")
    ds = Dataset(*roots)
    eps = list(ds.episodes(success_only))
    if not eps:
        raise DatasetError(f"{', '.join(map(str, roots))}: no {'successful ' if success_only else ''}episodes to train on")
    laws = {ep.meta.get("law") for ep in eps}
    mappings = {json.dumps(ep.meta.get("mapping"), sort_keys=True) for ep in eps}
    if len(laws) > 1:
        raise DatasetError(f"episodes were collected with different laws {sorted(map(str, laws))}: train one policy per law")
    if len(mappings) > 1:
        raise DatasetError("episodes were collected with different action mappings")
    field = "e_G" if input_kind == "gcev" else "e_C"
    old = [ep for ep in eps if ep.format < 2]
    if label == "commanded" and old:
        log.warning("train_label_applied_for_format_1", episodes=len(old),
                    detail="recording format 1 has no commanded action: those episodes are labelled with the applied one")
    column = "action_cmd" if label == "commanded" else "action"
    X = [ep.records[field] for ep in eps]
    Y = [np.clip(ep.records[column], -1.0, 1.0) for ep in eps]
    if pairing == "next":  # observation t+1 with action t (the paper's code): one sample fewer per episode
        X, Y = [x[1:] for x in X], [y[:-1] for y in Y]
    mapping = ActionMapping(**json.loads(mappings.pop())) if eps[0].meta.get("mapping") else ActionMapping()
    # the arm and the control period the demonstrations ran at, where every episode agrees (a checkpoint keeps them)
    arm = {k: (vals.pop() if len(vals := {ep.meta.get(k) for ep in eps}) == 1 else None) for k in ("robot", "period_s")}
    return X, Y, laws.pop(), mapping, [str(ep.path) for ep in eps], arm


def train(roots, out: str | Path, cfg: TrainConfig = TrainConfig(), plot: str | Path | None = None, progress: bool = True) -> dict:
    import torch

    from gac_runtime.common.progress import progress as progress_bar

    t0 = time.monotonic()
    X_eps, Y_eps, law, mapping, paths, arm = load_training_data(roots, cfg.input, cfg.success_only, cfg.label, cfg.pairing)
    train_ids, val_ids = split_episodes(len(X_eps), cfg.val_fraction, cfg.seed)
    n_val = len(val_ids)
    if len(train_ids) == 0:
        raise DatasetError("need at least two episodes (one to train on, one to validate)")
    Xtr = np.concatenate([X_eps[i] for i in train_ids]).astype(np.float32)
    Ytr = np.concatenate([Y_eps[i] for i in train_ids]).astype(np.float32)
    Xva = np.concatenate([X_eps[i] for i in val_ids]).astype(np.float32) if n_val else Xtr[:0]
    Yva = np.concatenate([Y_eps[i] for i in val_ids]).astype(np.float32) if n_val else Ytr[:0]
    h = hashlib.sha256()
    for x, y in zip(X_eps, Y_eps):
        h.update(np.ascontiguousarray(x).tobytes())
        h.update(np.ascontiguousarray(y).tobytes())
    data_hash = h.hexdigest()[:16]

    mean = Xtr.mean(axis=0) if cfg.normalize else np.zeros(6, np.float32)
    std = np.maximum(Xtr.std(axis=0), 1e-9) if cfg.normalize else np.ones(6, np.float32)
    Xtr, Xva = (Xtr - mean) / std, (Xva - mean) / std
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    model = build_mlp(tuple(cfg.hidden))
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=cfg.lr_decay)
    xt, yt = torch.from_numpy(Xtr), torch.from_numpy(Ytr)
    xv, yv = torch.from_numpy(Xva), torch.from_numpy(Yva)
    lossf = torch.nn.MSELoss()

    def val_loss() -> float:
        if not n_val:
            return float("nan")
        with torch.no_grad():
            return float(lossf(model(xv), yv))

    hist = {"train": [], "val": []}
    bar = progress_bar(range(cfg.max_epochs), desc=f"train {cfg.input}", unit="epoch", enabled=progress)
    try:
        best, best_state, best_epoch, interrupted = _epochs(bar, model, opt, sched, lossf, xt, yt, gen, cfg, val_loss,
                                                            n_val, hist)
    finally:
        bar.close()
    model.load_state_dict(best_state)
    meta = {"dataset_hash": data_hash, "dataset_roots": [str(r) for r in roots], "episodes": len(X_eps),
            "train_episodes": len(train_ids), "val_episodes": int(n_val), "samples": int(len(Xtr) + len(Xva)),
            "best_epoch": best_epoch, "best_val_loss": best, "epochs_run": len(hist["train"]), "config": asdict(cfg),
            "history": hist, "input_mean": mean.astype(float).tolist(), "input_std": std.astype(float).tolist(),
            "interrupted": interrupted, "robot": arm["robot"], "period_s": arm["period_s"]}
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(out, model, cfg.input, law, cfg.hidden, mapping, meta)
    if plot:
        _plot(hist, best_epoch, plot, f"{law.upper()}+{'GCEV' if cfg.input == 'gcev' else 'CEV'}")
    summary = {"checkpoint": str(out), "law": law, "input": cfg.input, "samples": meta["samples"], "episodes": len(X_eps),
               "epochs": meta["epochs_run"], "best_epoch": best_epoch, "initial_val_loss": hist["val"][0],
               "best_val_loss": best, "wall_time_s": time.monotonic() - t0, "dataset_hash": data_hash,
               "interrupted": interrupted, "robot": arm["robot"], "period_s": arm["period_s"]}
    log.info("train_done", **{k: v for k, v in summary.items() if k != "checkpoint"})
    return summary


def _epochs(bar, model, opt, sched, lossf, xt, yt, gen, cfg, val_loss, n_val, hist):
    """The epochs to early stopping: (best score, its weights, its epoch, interrupted). Ctrl-C ends them with the best
    so far (interrupted True); before the first epoch has ended there is none, and the interrupt goes on."""
    import torch

    best, best_state, best_epoch, since = float("inf"), None, -1, 0
    try:
        for epoch in bar:
            model.train()
            perm = torch.randperm(len(xt), generator=gen)
            total = 0.0
            for i in range(0, len(xt), cfg.batch):
                idx = perm[i : i + cfg.batch]
                opt.zero_grad()
                loss = lossf(model(xt[idx]), yt[idx])
                loss.backward()
                opt.step()
                total += float(loss.detach()) * len(idx)
            sched.step()
            model.eval()
            tl, vl = total / len(xt), val_loss()
            hist["train"].append(tl)
            hist["val"].append(vl)
            bar.set_postfix(train=f"{tl:.4g}", val=f"{vl:.4g}")
            score = vl if n_val else tl
            if score < best - 1e-7:
                best, best_epoch, since = score, epoch, 0
                best_state = {k: v.clone() for k, v in model.state_dict().items()}
            else:
                since += 1
                if since >= cfg.patience:
                    break
    except KeyboardInterrupt:
        if best_state is None:
            raise
        return best, best_state, best_epoch, True
    return best, best_state, best_epoch, False


def _plot(hist, best_epoch, path, title) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogy(hist["train"], label="train")
    ax.semilogy(hist["val"], label="validation")
    ax.axvline(best_epoch, color="gray", ls=":", label=f"best epoch {best_epoch}")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE of the action")
    ax.set_title(f"behaviour cloning, {title}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
