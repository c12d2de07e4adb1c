"""`gac model`: the arm model's tool pose and Jacobian conditioning at a configuration."""

from __future__ import annotations

from gac_runtime.cli.common import EXIT_OK, fail

NAME = "model"
HELP = "print the arm model's tool pose and Jacobian conditioning"
EXAMPLE = """examples:
  gac model --q 0 20 -30 0 -40 0
  gac model --robot fr3 --q 0 -15 0 -140 0 125 0
"""


def add_arguments(p) -> None:
    from gac_runtime.model.registry import ROBOTS

    p.add_argument("--robot", "--name", dest="name", default="lrmate200id7l", choices=sorted(ROBOTS),
                   help="robot model (--name: its old spelling)")
    p.add_argument("--q", type=float, nargs="+", metavar="DEG", help="joint angles in degrees, one a joint (default: home)")


def run(args) -> int:
    import numpy as np

    from gac_runtime.model.kinematics import Kinematics
    from gac_runtime.model.registry import get_robot

    robot = get_robot(args.name)
    if args.q is not None and len(args.q) != robot.dof:
        return fail(f"--q: {robot.name} has {robot.dof} joints, got {len(args.q)} angles")
    kin = Kinematics(robot)
    q = np.deg2rad(args.q) if args.q else np.array(robot.q_home)
    g = kin.forward(q)
    np.set_printoptions(precision=4, suppress=True)
    print(f"{robot.name}: {robot.dof} joints, model {robot.model_path}")
    print(f"joint limits (deg) = {np.rad2deg(robot.q_min).round(1)} .. {np.rad2deg(robot.q_max).round(1)}")
    print(f"joint speed limits (deg/s) = {np.rad2deg(robot.qdot_max).round(0)}")
    print(f"torque limits (N m) = {np.array(robot.torque.tau_max)}, torque rate {np.array(robot.torque.tau_rate_max)} N m/s"
          + (" (gravity compensated by the robot)" if robot.torque.gravity_compensated else ""))
    print(f"q (deg) = {np.rad2deg(q)}")
    print(f"tool pose g =\n{g}")
    kin.update(q)
    print(f"body Jacobian singular values = {np.linalg.svd(kin.jacobian_body())[1]}")
    return EXIT_OK
