"""The gain-scheduling policy a = mu(s): the MLP, its checkpoint, and a numpy forward pass for the loop.

s is e_G (GCEV, the proposed approach) or e_C (CEV, the baseline); a in [-1, 1]^6 maps to gains via h(a).
Training uses torch (``gac_runtime.train``); the control loop runs ``NumpyPolicy``: the same weights in
numpy, one thread, no autograd, a few microseconds per tick.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gac_runtime.common.errors import PolicyError
from gac_runtime.core.mapping import ActionMapping

INPUTS = ("gcev", "cev")
FORMAT = "gac-policy-2"  # 2: a SHA-256 of the weights, checked at load (1 is still read, without it)
FORMATS_READ = ("gac-policy-1", FORMAT)


def weights_digest(weights) -> str:
    """SHA-256 over every layer's weights and biases (float64, in order): what a checkpoint promises to hold."""
    import hashlib

    h = hashlib.sha256()
    for W, b in weights:
        h.update(np.ascontiguousarray(W, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(b, dtype=np.float64).tobytes())
    return h.hexdigest()


def build_mlp(hidden: tuple[int, ...] = (128, 128, 128), n_in: int = 6, n_out: int = 6):
    """MLP n_in -> hidden... -> n_out, ReLU between, tanh output (the paper's 6 -> [128] x 3 -> 6)."""
    import torch.nn as nn

    layers, prev = [], n_in
    for h in hidden:
        layers += [nn.Linear(prev, h), nn.ReLU()]
        prev = h
    layers += [nn.Linear(prev, n_out), nn.Tanh()]
    return nn.Sequential(*layers)


@dataclass
class Checkpoint:
    path: str
    input: str  # "gcev" | "cev"
    law: str  # law the training data was collected with ("gac" | "cac")
    hidden: tuple[int, ...]
    mapping: dict
    weights: list[tuple[np.ndarray, np.ndarray]]  # (W, b) per linear layer
    meta: dict

    @property
    def method(self) -> str:
        """The paper's name of the combination: e.g. GAC+GCEV."""
        return f"{self.law.upper()}+{'GCEV' if self.input == 'gcev' else 'CEV'}"

    def check(self, input_kind: str | None = None, mapping: ActionMapping | None = None) -> None:
        """Refuse, with a clear message, a checkpoint that does not fit the runtime's configuration."""
        if input_kind is not None and input_kind != self.input:
            raise PolicyError(f"{self.path}: policy input is {self.input!r} but the runtime is configured for {input_kind!r} "
                              "(policy.input in the run config)")
        if mapping is not None:
            mine = ActionMapping(**self.mapping)
            if mine != mapping:
                raise PolicyError(f"{self.path}: policy action mapping {self.mapping} differs from the runtime's "
                                  f"{mapping.to_dict()} (controller.mapping): its actions would mean other gains")


def save_checkpoint(path: str | Path, model, input_kind: str, law: str, hidden, mapping: ActionMapping, meta: dict) -> None:
    import torch

    from gac_runtime import __version__

    if input_kind not in INPUTS:
        raise ValueError(f"input: expected one of {INPUTS}, got {input_kind!r}")
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    keys = sorted({k.split(".")[0] for k in state}, key=int)
    digest = weights_digest([(state[f"{k}.weight"].numpy().astype(np.float64), state[f"{k}.bias"].numpy().astype(np.float64)) for k in keys])
    torch.save(
        {
            "format": FORMAT,
            "weights_sha256": digest,
            "state_dict": state,
            "input": input_kind,
            "law": law,
            "hidden": list(hidden),
            "mapping": mapping.to_dict(),
            "versions": {"gac_runtime": __version__, "torch": str(torch.__version__)},
            "meta": meta,
        },
        str(path),
    )


_PRELOADED: dict[str, Checkpoint] = {}


def preload(*checkpoints: Checkpoint) -> None:
    """``load_checkpoint`` of these paths returns these, already read and checked (an evaluation's workers get them
    from the driver, which loaded them: no worker imports torch for them)."""
    for ck in checkpoints:
        _PRELOADED[str(Path(ck.path))] = ck


def load_checkpoint(path: str | Path) -> Checkpoint:
    preloaded = _PRELOADED.get(str(Path(path)))
    if preloaded is not None:
        return preloaded
    import torch

    path = Path(path)
    try:
        blob = torch.load(str(path), map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise PolicyError(f"{path}: no such checkpoint") from None
    except Exception as e:  # noqa: BLE001 - any unreadable file is a PolicyError with its name
        raise PolicyError(f"{path}: not a readable policy checkpoint ({type(e).__name__}: {e})") from None
    if not isinstance(blob, dict) or blob.get("format") not in FORMATS_READ:
        raise PolicyError(f"{path}: not a gac policy checkpoint (format {blob.get('format') if isinstance(blob, dict) else None!r}; "
                          f"this runtime reads {', '.join(FORMATS_READ)})")
    try:
        sd = blob["state_dict"]
        n = len(blob["hidden"]) + 1
        keys = sorted({k.split(".")[0] for k in sd}, key=int)
        if len(keys) != n:
            raise PolicyError(f"{path}: {len(keys)} linear layers in the weights, {n} expected from hidden={blob['hidden']}")
        weights = [(sd[f"{k}.weight"].numpy().astype(np.float64), sd[f"{k}.bias"].numpy().astype(np.float64)) for k in keys]
    except (KeyError, AttributeError, TypeError, ValueError) as e:
        raise PolicyError(f"{path}: malformed checkpoint ({type(e).__name__}: {e})") from None
    _check_weights(path, weights, blob)
    return Checkpoint(str(path), blob["input"], blob.get("law", "gac"), tuple(blob["hidden"]), blob["mapping"], weights,
                      {**blob.get("meta", {}), "versions": blob.get("versions")})


def _check_weights(path, weights, blob: dict) -> None:
    """Before any motion: the layers chain 6 -> ... -> 6, every number is finite, the digest (format 2) matches."""
    n_in = 6
    for i, (W, b) in enumerate(weights):
        if W.ndim != 2 or b.shape != (W.shape[0],) or W.shape[1] != n_in:
            raise PolicyError(f"{path}: layer {i} has weights {W.shape} and bias {b.shape}; its input is {n_in} wide")
        n_in = W.shape[0]
        if not (np.all(np.isfinite(W)) and np.all(np.isfinite(b))):
            raise PolicyError(f"{path}: layer {i} holds non-finite weights")
    if n_in != 6:
        raise PolicyError(f"{path}: the network outputs {n_in} values; an action has 6")
    if blob.get("format") == FORMAT and blob.get("weights_sha256") != weights_digest(weights):
        raise PolicyError(f"{path}: the weights do not match the checkpoint's SHA-256 (corrupted or edited): refused")


class NumpyPolicy:
    """The checkpoint's MLP in numpy: ReLU hidden layers, tanh output."""

    def __init__(self, ckpt: Checkpoint):
        self.W = [np.ascontiguousarray(W) for W, _ in ckpt.weights]
        self.b = [b.copy() for _, b in ckpt.weights]
        self.mean = np.array(ckpt.meta.get("input_mean", np.zeros(6)), dtype=float)
        self.inv_std = 1.0 / np.array(ckpt.meta.get("input_std", np.ones(6)), dtype=float)

    def __call__(self, s: np.ndarray) -> np.ndarray:
        x = (s - self.mean) * self.inv_std  # the training set's standardization (identity when trained without)
        last = len(self.W) - 1
        for i, (W, b) in enumerate(zip(self.W, self.b)):
            x = W @ x + b
            x = np.tanh(x) if i == last else np.maximum(x, 0.0)
        return x


class PolicySchedule:
    """A learned base gain source for the runtime: stiffness = h(mu(s)); s = e_G or e_C per the checkpoint."""

    name = "PolicySchedule"

    def __init__(self, ckpt: Checkpoint, mapping: ActionMapping):
        self.ckpt = ckpt
        self.input = ckpt.input
        self.policy = NumpyPolicy(ckpt)
        self.mapping = mapping
        self.index = 0

    def reset(self) -> None:
        pass

    @property
    def phase(self) -> str:
        return "policy"

    def stiffness(self, s: np.ndarray, t: float) -> np.ndarray:
        return self.mapping.gains(self.policy(s))

    def mlp(self) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What a compiled tick needs to run ``stiffness`` (control.compiled): the layers' W and b, the input's mean
        and 1/std, the mapping's scale and offset."""
        p, m = self.policy, self.mapping
        return p.W, p.b, p.mean, p.inv_std, np.array(m.scale), np.array(m.offset)
