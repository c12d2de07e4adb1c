"""Tick compute time of part of the hot path: kinematics update + admittance law, per law. Prints JSON.

Not the whole tick (F/T, gains, safety, the limiter and the send are not in it): benchmarks/tick_full.py measures that.
Each law on its reference (numpy) path and on the compiled fast path. Target (0.1's runtime issue): p99 under 150 us. Run: .venv/bin/python benchmarks/tick_compute.py [--ticks N]
"""

import argparse
import gc
import json
import platform
import time

import numpy as np

from gac_runtime.core import geometry as G
from gac_runtime.core import kernels as K
from gac_runtime.core.laws import make_law
from gac_runtime.core.mapping import PAPER_MAPPING
from gac_runtime.model.kinematics import Kinematics
from gac_runtime.robots import LRMATE200ID7L as robot


def measure(law_name: str, ticks: int, rng, policy=None, fast: bool = False) -> dict:
    kin = Kinematics(robot)
    law = make_law(law_name, [4, 4, 4, 1, 1, 1], 0.008, np.array(robot.qdot_max) * 0.5, fast=fast)
    if fast:
        K.compile_all()
    g_d = kin.forward(robot.q_home) @ G.make_pose(p=[0.0, 0.0, -0.05])
    qs = np.array(robot.q_home) + rng.normal(scale=0.05, size=(ticks, 6))
    k = PAPER_MAPPING.gains(rng.uniform(-1, 1, 6))
    d = PAPER_MAPPING.damping(k)
    T_e = rng.normal(size=6)
    samples = np.empty(ticks, dtype=np.int64)
    gc.disable()
    try:
        for i in range(ticks):
            t0 = time.perf_counter_ns()
            kin.update(qs[i])
            g = kin.pose()
            e = law.error(g, g_d)
            if policy is not None:  # the learned schedule: a = mu(e), k = h(a), K_d = 8 sqrt(k)
                k = PAPER_MAPPING.gains(policy(e))
                d = PAPER_MAPPING.damping(k)
            law.step(g, g_d, kin.jacobian_body(), T_e, k, d)
            samples[i] = time.perf_counter_ns() - t0
    finally:
        gc.enable()
    us = samples[100:] / 1e3  # drop warm-up
    return {"p50": float(np.percentile(us, 50)), "p99": float(np.percentile(us, 99)), "max": float(us.max())}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=20000)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    result = {
        "benchmark": "tick_compute",
        "what": "Kinematics.update + pose + J_b + error vector + law.step (+ policy forward pass and h(a)), one tick, gc off",
        "ticks": args.ticks,
        "machine": {"python": platform.python_version(), "processor": platform.machine()},
        "target_p99_us": 150.0,
        "tick_compute_us": {law: measure(law, args.ticks, rng) for law in ("gac", "cac")},
    }
    for law in ("gac", "cac"):
        result["tick_compute_us"][f"{law} fast"] = measure(law, args.ticks, rng, fast=True)
    # with the policy in the loop (an untrained network of the paper's shape: inference cost only)
    import tempfile

    from gac_runtime.core.mapping import ActionMapping
    from gac_runtime.learning.policy import NumpyPolicy, build_mlp, load_checkpoint, save_checkpoint

    path = tempfile.mktemp(suffix=".pt")
    save_checkpoint(path, build_mlp(), "gcev", "gac", (128, 128, 128), ActionMapping(), {})
    result["tick_compute_us"]["gac+policy"] = measure("gac", args.ticks, rng, NumpyPolicy(load_checkpoint(path)))
    result["tick_compute_us"]["gac+policy fast"] = measure("gac", args.ticks, rng, NumpyPolicy(load_checkpoint(path)), fast=True)
    result["meets_target"] = all(v["p99"] < 150.0 for v in result["tick_compute_us"].values())
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
