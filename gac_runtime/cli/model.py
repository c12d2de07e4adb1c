"""`gac model`: the arm model's tool pose and Jacobian conditioning at a configuration."""

from __future__ import annotations

from gac_runtime.cli.common import EXIT_OK

NAME = "model"
HELP = "print the arm model's tool pose and Jacobian conditioning"
EXAMPLE = """example:
  gac model --q 0 20 -30 0 -40 0
"""


def add_arguments(p) -> None:
    p.add_argument("--name", default="lrmate200id7l", help="robot model")
    p.add_argument("--q", type=float, nargs=6, metavar="DEG", help="joint angles in degrees (default: home)")


def run(args) -> int:
    import numpy as np

    from gac_runtime.model.kinematics import Kinematics
    from gac_runtime.model.registry import get_robot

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
    return EXIT_OK
