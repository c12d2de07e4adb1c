"""`gac demo`: the main job: the emulator (realtime) and the runtime against it, as two processes."""

from __future__ import annotations

from gac_runtime.cli.common import fail, nonneg_float, port, shipped, write_json
from gac_runtime.common.errors import ConfigValueError
from gac_runtime.model.registry import ROBOTS
from gac_runtime.robots.registry import emulated, get_link

NAME = "demo"
HELP = "the main job: emulator (realtime) + runtime on a task, two processes"
EXAMPLE = """examples:
  gac demo                                  GAC on the default hole; exits 0 when the peg is in
  gac demo --task case1 --law cac           the Cartesian baseline on the tilted hole
  gac demo --mode lockstep                  deterministic, faster than real time
  gac demo --link stream-motion             as on a real cell: J519 to the arm, RDT from the F/T box
  gac demo --robot fr3                      a Franka FR3 over FCI, driven through Franka's own pylibfranka
  gac demo --robot ur5e                     a UR5e over RTDE, driven through ur_rtde
"""


def add_arguments(p) -> None:
    p.add_argument("--task", default="default", help="task name or YAML path")
    p.add_argument("--law", choices=["gac", "cac", "gic", "cic"], help="the law (default: the runtime config's; gic / "
                   "cic: torque control, on a torque-driven arm: --robot fr3)")
    p.add_argument("--robot", choices=sorted(ROBOTS), help="the arm (default: the configs'; fr3 runs over FCI, "
                   "--link franka)")
    p.add_argument("--mode", choices=["realtime", "lockstep"], default="realtime", help="the emulator's mode")
    p.add_argument("--link", choices=emulated(), help="default: gac, or the arm's own (--robot fr3: franka, --robot ur5e: ur); " + "; ".join(
        f"{n}: {get_link(n).summary}" + (" + the sensor as a Net F/T box" if get_link(n).demo_ft == "rdt" else "")
        for n in emulated()))
    p.add_argument("--config", metavar="PATH", help="runtime config (default: the shipped runtime.yaml)")
    p.add_argument("--emulator-config", metavar="PATH", help="emulator config (default: the shipped emulator.yaml)")
    p.add_argument("--summary-json", metavar="PATH", help="write both processes' summaries as JSON")
    p.add_argument("--gain-port", type=port, metavar="P", help="open the runtime's gain channel on P, to tune the demo "
                   "live (gac teleop --port P); default: off, the gains come from the schedule")
    p.add_argument("--link-timeout-ms", type=nonneg_float, default=200.0,
                   help="runtime stale-state and emulator watchdog timeout (a shared VM freezes processes for up to "
                        "~150 ms; the configs keep J519's 80 ms; 0: the configs' values)")


def run(args) -> int:
    from gac_runtime.apps.demo import run_two_processes
    from gac_runtime.cli.common import check_tasks
    from gac_runtime.model.registry import get_robot

    check_tasks([args.task])
    if args.robot is not None:
        desc = get_robot(args.robot)
        able = [n for n in emulated() if get_link(n).joints is None or desc.dof in get_link(n).joints]
        args.link = args.link or desc.own_link or able[0]  # the arm's own link: --robot fr3 alone runs over FCI
        try:
            get_link(args.link).check_arm(get_robot(args.robot))
        except ConfigValueError as e:
            return fail(f"--robot {args.robot}: {e.message}")
    args.link = args.link or "gac"
    if args.law in ("gic", "cic") and not get_link(args.link).torque:
        return fail(f"--law {args.law}: link {args.link} carries no joint torques (a torque-driven arm: --robot fr3)")
    print(f"gac demo: starting the emulator ({args.mode}) and the runtime against it, task {args.task}", flush=True)
    cycles = max(1, int(round(args.link_timeout_ms / 8.0))) if args.link_timeout_ms else None
    rc, run_s, emu = run_two_processes(args.task, str(shipped(args.config, "runtime.yaml")),
                                       str(shipped(args.emulator_config, "emulator.yaml")), args.law,
                                       lambda s: print(s, flush=True), mode=args.mode, link_timeout_cycles=cycles,
                                       link=args.link, gain_port=args.gain_port, robot=args.robot)
    if emu is not None:
        c = emu["controller"]
        limits = (f"limit alarms {emu['alarms']}" if "alarms" in emu else f"commands beyond the limits {c['limit_violations']}")
        print(f"  emulator ({emu.get('protocol', 'gac')}): {c['cycles']} cycles, commands valid {c['commands_valid']}, missed "
              f"cycles {c['cycles_missed']}, peak contact force (true) {c['peak_force_n']:.1f} N, protective stops "
              f"{c['protective_stops']}, {limits}", flush=True)
    write_json(args.summary_json, {"run": run_s, "emulator": emu})
    print("RESULT:", "INSERTED" if run_s and run_s["success"] else "NOT INSERTED", flush=True)
    return rc
