"""`gac ft-calibrate`: the tool's mass and centre of mass (and the sensor bias) from a few wrist poses at rest."""

from __future__ import annotations

from pathlib import Path

from gac_runtime.cli.common import EXIT_OK, positive_float, positive_int, write_json

NAME = "ft-calibrate"
HELP = "identify the tool's mass and centre of mass from F/T readings in a few poses, into a config"
EXAMPLE = """example (the arm moves through 7 wrist poses about home at 20 % speed):
  gac ft-calibrate --link stream-motion --host 192.168.1.20 --ft rdt --ft-host 192.168.1.30 --out cell/runtime.yaml
"""


def add_arguments(p) -> None:
    from gac_runtime.cli.run import add_link_arguments

    add_link_arguments(p)
    p.add_argument("--out", required=True, help="the runtime config to write: the --config's, with ft.tool_mass_kg and "
                                                "ft.tool_com_m set (refused if it exists)")
    p.add_argument("--spread-deg", type=positive_float, default=40.0, help="how far the wrist turns from home")
    p.add_argument("--samples", type=positive_int, default=30, help="readings averaged per pose")
    p.add_argument("--speed-scale", type=positive_float, default=0.2, help="fraction of the joint speed limits for the moves")
    p.add_argument("--summary-json", metavar="PATH", help="write the identification (mass, COM, bias, residuals) as JSON")


def run(args) -> int:
    import yaml

    from gac_runtime.apps.setup import calibrate_tool, calibration_poses
    from gac_runtime.cli.run import load_config
    from gac_runtime.cli.common import shipped
    from gac_runtime.common.config import load_yaml
    from gac_runtime.common.errors import UsageError
    from gac_runtime.control.ft import FtProcessor
    from gac_runtime.control.task import load_task
    from gac_runtime.model.kinematics import Kinematics
    from gac_runtime.model.registry import get_robot
    from gac_runtime.runtime import make_robot

    out = Path(args.out)
    if out.exists():
        raise UsageError(f"--out: {out} exists; give a new file")
    cfg = load_config(args)
    desc = get_robot(cfg.robot.model)
    flange_T_tool = desc.flange_T_tool if cfg.robot.tool is None else cfg.robot.tool.matrix()
    import numpy as np

    kin = Kinematics(desc, np.array(flange_T_tool))
    ft = FtProcessor(cfg.ft, desc, np.array(flange_T_tool), cfg.controller.period_s)
    robot = make_robot(cfg, load_task(cfg.task))
    robot.open_devices()
    try:
        res = calibrate_tool(robot, kin, ft, calibration_poses(desc.q_home, args.spread_deg, desc.q_min, desc.q_max), args.samples, args.speed_scale)
    finally:
        robot.release()
    data = load_yaml(shipped(args.config, "runtime.yaml"))
    data.setdefault("ft", {})
    data["ft"]["tool_mass_kg"] = round(res["tool_mass_kg"], 5)
    data["ft"]["tool_com_m"] = [round(v, 5) for v in res["tool_com_m"]]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("# written by `gac ft-calibrate`: ft.tool_mass_kg and ft.tool_com_m identified from "
                   f"{res['poses']} poses (residuals {res['residual_force_n']:.3g} N, {res['residual_torque_nm']:.3g} N m)\n"
                   + yaml.safe_dump(data, sort_keys=False))
    write_json(args.summary_json, res)
    print(f"tool mass {res['tool_mass_kg']:.4f} kg, centre of mass {np.round(res['tool_com_m'], 4).tolist()} m (sensor frame); "
          f"residuals {res['residual_force_n']:.3g} N, {res['residual_torque_nm']:.3g} N m -> {out}")
    return EXIT_OK
