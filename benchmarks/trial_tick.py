"""The in-process trial's tick against MuJoCo's own step (issue 27 item 3): what a study pays per tick. Prints JSON.

- trial: the real Runtime loop (robot pacing) on the in-process torque-driven arm, GIC on paper_default with the
  fixed schedule (or ``--checkpoint``'s policy, as Table I's trials), as `gac eval` and `gac reproduce` run their
  trials; wall time per tick of the whole run (runtime and emulated arm), best of ``--repeats``.
- mj_step: the time the same trial spent in MuJoCo's mj_step (its physics substeps per 2 ms cycle), per tick.
- ``--tree PATH``: the same measurement of another checkout (a `git worktree` of the previous tree), run in turns with
  this one in the same call, so that the figure is a ratio measured side by side.
Target: trial tick <= 1.5x its mj_step time.
Run: .venv/bin/python benchmarks/trial_tick.py [--repeats N] [--tree PATH] [--law gic|cic] [--checkpoint PT]
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path


class _TimedMujoco:
    """The mujoco module as the emulator's physics sees it, with the time spent in mj_step added up."""

    def __init__(self, mujoco):
        self._m, self.step_s = mujoco, 0.0

    def __getattr__(self, name):
        return getattr(self._m, name)

    def mj_step(self, *a, **kw):
        t0 = time.perf_counter()
        self._m.mj_step(*a, **kw)
        self.step_s += time.perf_counter() - t0


def measure(law: str, repeats: int, checkpoint: str | None = None) -> dict:
    import mujoco

    import gac_runtime
    from gac_runtime.common import log
    from gac_runtime.control.task import load_task
    from gac_runtime.emulator import physics
    from gac_runtime.runtime import Runtime, load_run_config, make_robot
    from gac_runtime.runtime.config import torque_overrides

    log.configure("error")
    # this tree's own config and task files (an editable install maps gac_runtime.configs to the installed checkout's)
    configs = Path.cwd() / "configs"
    task = load_task(str(configs / "tasks" / "paper_default.yaml"))
    policy = {}
    if checkpoint:
        from gac_runtime.learning.policy import load_checkpoint

        policy = {"policy.checkpoint": checkpoint, "policy.input": load_checkpoint(checkpoint).input}
    cfg = load_run_config(configs / "runtime.yaml", overrides={**torque_overrides(), "controller.law": law, "loop.pacing": "robot",
                                     "gain_channel.enabled": False, "link.sim.seed": 1, "episode.seed": 1, **policy})
    best = None
    for _ in range(repeats):
        physics.mujoco = timed = _TimedMujoco(mujoco)  # the trial's own physics, timed where the emulator calls it
        try:
            rt = Runtime(cfg, make_robot(cfg, task), task)
            t0 = time.perf_counter()
            s = rt.run()
            wall = time.perf_counter() - t0
        finally:
            physics.mujoco = mujoco
        if best is None or wall / s.ticks < best[0]:
            best = (wall / s.ticks, timed.step_s / s.ticks, s)
    tick, step, s = best
    return {"package": str(Path(gac_runtime.__file__).parent), "law": law, "checkpoint": checkpoint, "ticks": s.ticks,
            "stop_reason": str(s.stop_reason), "tick_us": tick * 1e6, "mj_step_us": step * 1e6, "ratio_to_mj_step": tick / step}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--law", choices=("gic", "cic"), default="gic")
    ap.add_argument("--tree", help="another checkout to measure in turns with this one")
    ap.add_argument("--checkpoint", help="a policy checkpoint as the gain source (default: the fixed schedule)")
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)  # a single measurement of this tree
    a = ap.parse_args()
    if a.checkpoint and not Path(a.checkpoint).is_file():
        sys.exit(f"--checkpoint: {a.checkpoint} is not a file (give a policy checkpoint, e.g. one gac train wrote)")
    if a.one:
        print(json.dumps(measure(a.law, a.repeats, a.checkpoint)))
        return
    trees = {"this": Path(__file__).resolve().parents[1]}
    if a.tree:
        trees["other"] = Path(a.tree).resolve()
        if not (trees["other"] / "gac_runtime").is_dir():
            sys.exit(f"--tree: {a.tree} has no gac_runtime/ (give a checkout of this project, e.g. a git worktree)")
    here = Path(__file__).resolve()
    out: dict = {"benchmark": "trial_tick", "target_ratio_to_mj_step": 1.5}
    for name, tree in trees.items():  # each in its own process, with its own tree first on the path
        env = {**os.environ, "PYTHONPATH": str(tree)}
        extra = ["--checkpoint", str(Path(a.checkpoint).resolve())] if a.checkpoint else []
        r = subprocess.run([sys.executable, str(here), "--one", "--law", a.law, "--repeats", str(a.repeats), *extra],
                           capture_output=True, text=True, env=env, cwd=tree)
        if r.returncode != 0:
            sys.exit(f"{name} ({tree}): {r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode}")
        out[name] = {"tree": str(tree), **json.loads(r.stdout)}
    if "other" in out:
        out["speedup_vs_other"] = out["other"]["tick_us"] / out["this"]["tick_us"]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
