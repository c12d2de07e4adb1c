"""The `gac` command: one subcommand per job. `gac --help` lists them."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gac_runtime import __version__
from gac_runtime import log as gac_log
from gac_runtime.config import ConfigError, load

REPO_ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = REPO_ROOT / "configs"


def _schemas() -> dict:
    from gac_runtime.schema import DemoConfig

    return {"demo": DemoConfig}


def _fail(message: str, code: int = 2) -> int:
    print(f"gac: error: {message}", file=sys.stderr)
    return code


def _write_json(path: str | None, payload: dict) -> None:
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(payload, indent=2) + "\n")


# ----------------------------------------------------------------------------- subcommands


def cmd_demo(args) -> int:
    from gac_runtime.demo import Progress, run_demo
    from gac_runtime.schema import DemoConfig

    cfg = load(args.config, DemoConfig)
    if args.law:
        from dataclasses import replace

        cfg = replace(cfg, controller=replace(cfg.controller, law=args.law))

    def show(p: Progress) -> None:
        print(
            f"[{p.run:>11}] t={p.t:5.2f}s  |p-p_d|={p.err_p * 1e3:8.3f} mm  "
            f"angle(R_d^T R)={p.err_r:8.5f} rad  speed scale={p.scale:4.2f}",
            flush=True,
        )

    print(
        f"gac demo: {cfg.controller.law.upper()} on {cfg.robot.model} in MuJoCo, start {list(cfg.start.position)} m / "
        f"{list(cfg.start.rpy_deg)} deg from the goal, {cfg.duration_s:g} s at dt = {cfg.controller.period_s} s",
        flush=True,
    )
    result = run_demo(cfg, progress=show)
    print()
    runs = [("task", result.task)] + ([("transformed", result.transformed)] if result.transformed else [])
    for name, r in runs:
        tc = f"{r.t_converged:.2f} s" if r.t_converged is not None else "never"
        print(
            f"{name:>11}: {'converged' if r.converged else 'NOT converged'}; final |p-p_d| = {r.err_p * 1e3:.4f} mm, "
            f"rotation error = {r.err_r:.2e} rad; inside {cfg.tolerance_m * 1e3:g} mm / {cfg.tolerance_rad:g} rad "
            f"from t = {tc}; {r.ticks} ticks in {r.wall_s:.2f} s wall; tick compute (kinematics + law) "
            f"p50 {r.tick_compute_us['p50']:.0f} us, p99 {r.tick_compute_us['p99']:.0f} us"
        )
    if result.max_gcev_difference is not None:
        print(
            f"left-invariance: task transformed by rpy {list(result.transform_rpy_deg)} deg about the goal; "
            f"max |e_G(task) - e_G(transformed)| over the run = {result.max_gcev_difference:.2e}"
        )
    print("RESULT:", "CONVERGED" if result.converged else "NOT CONVERGED")
    _write_json(args.summary_json, result.to_dict())
    return 0 if result.converged else 1


def cmd_config_check(args) -> int:
    schema = _schemas()[args.schema]
    cfg = load(args.path, schema)
    print(f"{args.path}: valid {schema.__name__}")
    if args.show:
        import yaml

        from gac_runtime.config import to_dict

        print(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    return 0


def cmd_model(args) -> int:
    import numpy as np

    from gac_runtime.kinematics import Kinematics
    from gac_runtime.robots import get_robot

    robot = get_robot(args.name)
    kin = Kinematics(robot)
    q = np.deg2rad(args.q) if args.q else np.array(robot.q_home)
    g = kin.forward(q)
    np.set_printoptions(precision=4, suppress=True)
    print(f"{robot.name}: {robot.dof} joints, model {robot.model_path}")
    print(f"q (deg) = {np.rad2deg(q)}")
    print(f"tool pose g =\n{g}")
    kin.update(q)
    print(f"body Jacobian singular values = {np.linalg.svd(kin.jacobian_body())[1]}")
    return 0


# ----------------------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gac", description="Geometric admittance control runtime.")
    p.add_argument("--version", action="version", version=f"gac_runtime {__version__}")
    p.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    p.add_argument("--log-json", metavar="PATH", help="also write every log event as a JSON line to PATH")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    d = sub.add_parser("demo", help="in-process closed loop of the arm in MuJoCo; prints how it converged")
    d.add_argument("--config", default=str(CONFIG_DIR / "demo.yaml"), help="demo config YAML (default: %(default)s)")
    d.add_argument("--law", choices=["gac", "cac"], help="override controller.law")
    d.add_argument("--summary-json", metavar="PATH", help="write the outcome as JSON to PATH")
    d.set_defaults(func=cmd_demo)

    c = sub.add_parser("config", help="configuration files")
    csub = c.add_subparsers(dest="config_command", metavar="ACTION", required=True)
    cc = csub.add_parser("check", help="validate a YAML file against its schema")
    cc.add_argument("path")
    cc.add_argument("--schema", default="demo", choices=sorted(_schemas()))
    cc.add_argument("--show", action="store_true", help="print the config with every default filled in")
    cc.set_defaults(func=cmd_config_check)

    m = sub.add_parser("model", help="print the arm model's tool pose and Jacobian conditioning")
    m.add_argument("--name", default="lrmate200id7l")
    m.add_argument("--q", type=float, nargs=6, metavar="DEG", help="joint angles in degrees (default: home)")
    m.set_defaults(func=cmd_model)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    gac_log.configure(args.log_level, args.log_json)
    try:
        return args.func(args)
    except ConfigError as e:
        return _fail(str(e))
    except KeyboardInterrupt:
        return _fail("interrupted", 130)


if __name__ == "__main__":
    sys.exit(main())
