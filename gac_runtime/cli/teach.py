"""`gac teach`: the hole pose of a task from the peg held in the hole (jogged there by hand), into a task file."""

from __future__ import annotations

from pathlib import Path

from gac_runtime.cli.common import EXIT_OK, nonneg_float, positive_int

NAME = "teach"
HELP = "write a task file whose hole is where the peg is held now"
EXAMPLE = """example (peg jogged into the hole, tip at its bottom):
  gac teach --link stream-motion --host 192.168.1.20 --from default --out cell/tasks/mine.yaml
  gac teach --link sim --out /tmp/here.yaml --depth-m 0       (the emulated arm at its start: a hole right there)
"""


def add_arguments(p) -> None:
    from gac_runtime.cli.run import add_link_arguments

    add_link_arguments(p)
    p.add_argument("--from", dest="base", default="default", help="the task whose hole geometry, goal and start range to keep")
    p.add_argument("--out", required=True, help="the task file to write (refused if it exists)")
    p.add_argument("--depth-m", type=nonneg_float, help="how deep the peg tip is in the hole, m (default: the hole's depth)")
    p.add_argument("--samples", type=positive_int, default=25, help="statuses to average")
    p.add_argument("--name", help="the new task's name (default: the file's stem)")


def run(args) -> int:
    import yaml

    from gac_runtime.apps.setup import teach_hole
    from gac_runtime.cli.run import load_config
    from gac_runtime.common.config import to_dict
    from gac_runtime.common.errors import UsageError
    from gac_runtime.control.task import load_task
    from gac_runtime.model.kinematics import Kinematics
    from gac_runtime.model.registry import get_robot
    from gac_runtime.runtime import make_robot

    out = Path(args.out)
    if out.exists():
        raise UsageError(f"--out: {out} exists; give a new file")
    cfg = load_config(args)
    base = load_task(args.base)
    desc = get_robot(cfg.robot.model)
    kin = Kinematics(desc, None if cfg.robot.tool is None else cfg.robot.tool.matrix())
    robot = make_robot(cfg, load_task(cfg.task))
    depth = base.cfg.hole.depth_m if args.depth_m is None else args.depth_m
    task_cfg, info = teach_hole(robot, kin, base.cfg, depth, args.samples, name=args.name or out.stem)
    robot.release()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(f"# Task '{task_cfg.name}': hole taught by `gac teach` from the peg held {depth * 1e3:g} mm in, "
                   f"joints {info['q_deg']} deg\n" + yaml.safe_dump(to_dict(task_cfg), sort_keys=False))
    h = task_cfg.hole.pose
    print(f"hole at {list(h.position)} m, rpy {list(h.rpy_deg)} deg -> {out}")
    return EXIT_OK
