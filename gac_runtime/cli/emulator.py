"""`gac emulator`: the emulated robot (MuJoCo arm, F/T sensor, peg and hole) behind the UDP protocol."""

from __future__ import annotations

from gac_runtime.cli.common import (EXIT_FAULT, EXIT_OK, Events, add_set, config_arg, config_flag, fail, overrides, port,
                                    positive_float, positive_int, robot_flag, shipped, write_json)
from gac_runtime.common.config import Override
from gac_runtime.common.errors import ConfigValueError
from gac_runtime.robots.registry import emulated, get_link

NAME = "emulator"
HELP = "the emulated robot behind the UDP protocol (a separate process)"
EXAMPLE = """examples:
  gac emulator --task default --mode realtime        the robot for `gac run`, on udp://127.0.0.1:60015
  gac emulator --mode lockstep --port 0 --sessions 1 --summary-json emu.json
"""


def add_arguments(p) -> None:
    config_arg(p, "emulator.yaml", "emulator config")
    config_flag(p, "--task", "task", "task name or YAML path ('none': no hole)")
    config_flag(p, "--mode", "server.mode", "realtime (wall-clock cycles) or lockstep (a cycle per command)", choices=["realtime", "lockstep"])
    config_flag(p, "--host", "server.host", "address to bind")
    config_flag(p, "--port", "server.port", "UDP port to bind (0: any free port)", type=port)
    config_flag(p, "--cycle", "controller.cycle_s", "controller cycle, s (0.008 or 0.004 as J519)", type=float, metavar="S")
    config_flag(p, "--actuation", "controller.actuation", "velocity: servoed joints (a J519 arm); torque: joint motors taking "
                "TORQUE_COMMANDs (protocol v3; the paper's arm, for gac run --law gic|cic; use --cycle 0.002)",
                choices=["velocity", "torque"])
    config_flag(p, "--seed", "seed", "session i starts from a pose drawn with (seed, i)", type=int)
    config_flag(p, "--watchdog-cycles", "controller.watchdog_cycles", "watchdog stop after N cycles without a valid command",
                type=int, metavar="N")
    config_flag(p, "--spin", "server.spin_s", "gac protocol: poll for the next command S s before sleeping (lockstep: "
                "each wait; realtime: after each status); faster when the client has a core of its own; 0: off",
                type=float, metavar="S")
    config_flag(p, "--lockstep-timeout", "controller.lockstep_timeout_s", "lockstep: watchdog stop after S s without a command",
                type=float, metavar="S")
    robot_flag(p, "robot")
    config_flag(p, "--protocol", "protocol", "the robot link it speaks: " + "; ".join(
                f"{get_link(n).name}: {get_link(n).summary}" for n in emulated()) + " (fci: franka's other name, rtde: ur's)",
                choices=emulated(with_aliases=True))
    config_flag(p, "--ft", "ft", "also stream the F/T sensor: rdt (as an ATI Net F/T box), status (in the J519 v4 status), none",
                choices=["none", "rdt", "status"])
    config_flag(p, "--ft-port", "netft.port", "the Net F/T box's RDT port", type=port)
    config_flag(p, "--ft-host", "netft.host", "the Net F/T box's address (default: --host's, where given)")
    config_flag(p, "--delay-ms", "stream_motion.delay_s", "stream-motion: command-to-motion delay, ms", type=float,
                metavar="MS")
    add_set(p)
    p.add_argument("--sessions", type=positive_int, metavar="N", help="exit after N sessions")
    p.add_argument("--duration", type=positive_float, metavar="S", help="exit after S seconds")
    p.add_argument("--viewer", action="store_true", help="open the MuJoCo viewer (needs a display)")
    p.add_argument("--summary-json", metavar="PATH", help="write the counters as JSON at exit")
    p.add_argument("--events", metavar="PATH", help="JSON lines for a driving process: listening (address)")


def run(args) -> int:
    from gac_runtime.common.config import load_with
    from gac_runtime.control.task import load_task
    from gac_runtime.emulator.controller import EmulatedController
    from gac_runtime.emulator.netft_server import NetFtServer
    from gac_runtime.emulator.server import EmulatorProcessConfig
    from gac_runtime.model.registry import get_robot

    ov = overrides(args, {"task": lambda t: None if t == "none" else t, "delay_ms": lambda ms: ms / 1000.0})
    if getattr(args, "host", None) is not None and getattr(args, "ft_host", None) is None:  # one emulated cell, one address
        ov.append(Override("netft.host", args.host, "--host"))
    cfg = load_with(shipped(args.config, "emulator.yaml"), EmulatorProcessConfig, ov)
    link = get_link(cfg.protocol)
    if cfg.controller.actuation == "torque" and not link.torque:
        return fail(f"--actuation torque: link {link.name} carries no joint torques; a torque-driven arm speaks --protocol "
                    f"{' or '.join(n for n in emulated() if get_link(n).torque)}")
    try:
        link.check_arm(get_robot(cfg.robot))
    except ConfigValueError as e:
        return fail(f"--robot {cfg.robot}: {e.message}")
    task = None if cfg.task is None else load_task(cfg.task)
    controller = EmulatedController(get_robot(cfg.robot), cfg.controller, task, seed=cfg.seed)
    netft = None
    try:
        if cfg.ft == "rdt":
            netft = NetFtServer(cfg.netft, lambda: controller.last_wrench)
        emu = link.serve(controller, cfg, netft, args.viewer)
    except OSError as e:
        if netft is not None:
            netft.close()
        which = f"UDP {cfg.netft.host}:{cfg.netft.port}" if netft is None and cfg.ft == "rdt" else \
            e.filename if e.filename else f"TCP {cfg.server.host}:{link.fixed_port}" if link.fixed_port else \
            f"UDP {cfg.server.host}:{cfg.server.port}"
        return fail(f"cannot bind {which}: {e.strerror} (is another emulator running?)", EXIT_FAULT)
    ft = f", F/T as a Net F/T box on udp://{netft.address[0]}:{netft.address[1]}" if netft is not None else ""
    print(f"gac emulator: {cfg.robot} on {getattr(emu, 'scheme', 'udp')}://{emu.address[0]}:{emu.address[1]} ({link.name}), "
          f"{cfg.server.mode}, "
          f"cycle {getattr(emu, 'cycle_s', cfg.controller.cycle_s) * 1e3:g} ms, task {cfg.task}{ft}", flush=True)
    events = Events(args.events)
    events.emit("listening", host=emu.address[0], port=emu.address[1], protocol=cfg.protocol,
                ft_port=None if netft is None else netft.address[1])
    events.close()
    summary = emu.serve(max_sessions=args.sessions, max_duration_s=args.duration)
    write_json(args.summary_json, summary)
    c = summary["controller"]
    if summary.get("alarms"):
        print(f"gac emulator: {summary['alarms']} alarm(s): a command broke the threshold tables", flush=True)
    print(f"gac emulator: exit after {c['cycles']} cycles, {summary['sessions_done']} sessions; "
          f"commands valid {c['commands_valid']}, stale {c['commands_stale']}, missed cycles {c['cycles_missed']}; "
          f"watchdog stops {c['watchdog_stops']}, protective stops {c['protective_stops']}, error stops {c['error_stops']}; "
          f"bad packets {sum(v for k, v in summary['rx'].items() if k.endswith('Error'))}", flush=True)
    return EXIT_OK
