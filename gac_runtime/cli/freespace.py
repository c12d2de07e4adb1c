"""`gac freespace`: the in-process free-space closed loop, and its left-transformed rerun (Lemma 1 on the arm)."""

from __future__ import annotations

from gac_runtime.cli.common import (EXIT_FAILED, EXIT_OK, add_set, config_arg, config_flag, overrides, robot_flag, shipped,
                                    write_json)

NAME = "freespace"
HELP = "in-process free-space closed loop + left-invariance check"
EXAMPLE = """examples:
  gac freespace                 GAC from the configured start to the goal, then the task left-transformed
  gac freespace --law cac
  gac freespace --robot fr3     the same on the Franka FR3 (7 joints: the null space holds the elbow)
"""


def add_arguments(p) -> None:
    config_arg(p, "freespace.yaml", "free-space config")
    config_flag(p, "--law", "controller.law", "the law", choices=["gac", "cac"])
    robot_flag(p)
    add_set(p)
    p.add_argument("--summary-json", metavar="PATH", help="write the result as JSON")


def run(args) -> int:
    from gac_runtime.apps.freespace import DemoConfig, Progress, run_demo
    from gac_runtime.common.config import load_with

    cfg = load_with(shipped(args.config, "freespace.yaml"), DemoConfig, overrides(args))

    def show(p: Progress) -> None:
        print(f"[{p.run:>11}] t={p.t:5.2f}s  |p-p_d|={p.err_p * 1e3:8.3f} mm  "
              f"angle(R_d^T R)={p.err_r:8.5f} rad  speed scale={p.scale:4.2f}", flush=True)

    print(f"gac freespace: {cfg.controller.law.upper()} on {cfg.robot.model} in MuJoCo, start {list(cfg.start.position)} m / "
          f"{list(cfg.start.rpy_deg)} deg from the goal, {cfg.duration_s:g} s at dt = {cfg.controller.period_s} s", flush=True)
    result = run_demo(cfg, progress=show)
    print()
    runs = [("task", result.task)] + ([("transformed", result.transformed)] if result.transformed else [])
    for name, r in runs:
        tc = f"{r.t_converged:.2f} s" if r.t_converged is not None else "never"
        print(f"{name:>11}: {'converged' if r.converged else 'NOT converged'}; final |p-p_d| = {r.err_p * 1e3:.4f} mm, "
              f"rotation error = {r.err_r:.2e} rad; inside {cfg.tolerance_m * 1e3:g} mm / {cfg.tolerance_rad:g} rad "
              f"from t = {tc}; {r.ticks} ticks in {r.wall_s:.2f} s wall; tick compute (kinematics + law) "
              f"p50 {r.tick_compute_us['p50']:.0f} us, p99 {r.tick_compute_us['p99']:.0f} us")
    if result.max_gcev_difference is not None:
        print(f"left-invariance: task transformed by rpy {list(result.transform_rpy_deg)} deg about the goal; "
              f"max |e_G(task) - e_G(transformed)| over the run = {result.max_gcev_difference:.2e} "
              f"({'within' if result.invariant else 'OVER'} the tolerance {cfg.invariance_tolerance:g})")
    why = [w for w, bad in (("not converged", not result.converged), ("not left-invariant", result.invariant is False)) if bad]
    print("RESULT: PASS (converged" + (", left-invariant" if result.invariant else "") + ")" if result.passed
          else "RESULT: FAIL (" + ", ".join(why) + ")")
    write_json(args.summary_json, result.to_dict())
    return EXIT_OK if result.passed else EXIT_FAILED
