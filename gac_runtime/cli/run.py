"""`gac run`: the fixed-rate GAC loop on a task against a robot link, for one or more episodes."""

from __future__ import annotations

import argparse
import sys

from gac_runtime.cli.common import (EXIT_FAILED, EXIT_FAULT, EXIT_OK, Events, add_set, config_arg, config_flag, fail, nonneg_int,
                                    overrides, port, robot_flag, write_json)
from gac_runtime.common.config import Override
from gac_runtime.common.errors import UsageError
from gac_runtime.common.log import get_logger
from gac_runtime.robots.registry import LINKS, choices, get_link

log = get_logger(__name__)

NAME = "run"
HELP = "the fixed-rate GAC loop on task episodes against a robot link"
EXAMPLE = """examples:
  gac run --task case1 --summary-json run.json          against `gac emulator` on 127.0.0.1:60015
  gac run --link sim --task case1 --seed 3              the in-process emulated robot, no sockets
  gac run --gains policy:gac_gcev.pt --set loop.pacing=robot --episodes 10
"""


def add_arguments(p) -> None:
    add_link_arguments(p)
    config_flag(p, "--law", "controller.law", "gac (geometric admittance, body frame), cac (Cartesian baseline); the torque "
                "laws gic / cic need a torque-driven arm (--actuation torque)", choices=["gac", "cac", "gic", "cic"])
    config_flag(p, "--actuation", "link.sim.emulator.actuation", "--link sim: velocity-servoed joints, or torque motors "
                "(the paper's simulated arm, for --law gic|cic)", choices=["velocity", "torque"])
    _add_loop_arguments(p)


def add_link_arguments(p) -> None:
    """The run config and the robot link: what every command that drives the arm takes (run, teach, ft-calibrate)."""
    config_arg(p, "runtime.yaml", "runtime config")
    config_flag(p, "--task", "task", "task name or YAML path")
    robot_flag(p)
    config_flag(p, "--link", "link.kind", "; ".join(f"{k.name}: {k.summary}" for k in LINKS.values())
                + " ('udp' is gac's old name)", choices=choices())
    def keys(name: str) -> str:  # where --host / --port go, for each link that has an address
        return " or ".join(f"link.{k.section}.robot_{name}" for k in LINKS.values()
                           if k.addressed and not (name == "port" and k.fixed_port))

    p.add_argument("--host", help=f"the chosen link's robot host [config: {keys('host')}]")
    p.add_argument("--port", type=port, help=f"the chosen link's robot UDP port [config: {keys('port')}]")
    config_flag(p, "--ft", "link.ft.source", "F/T source: robot (the gac status), status (the J519 v4 status), rdt (a Net F/T box)",
                choices=["robot", "status", "rdt"])
    config_flag(p, "--ft-host", "link.ft.host", "the Net F/T box's host")
    config_flag(p, "--ft-port", "link.ft.port", "the Net F/T box's RDT port", type=port)
    config_flag(p, "--seed", "link.sim.seed", "start-pose seed of the in-process robot", type=int)
    config_flag(p, "--period", "controller.period_s", "control period, s (also raises stale-ticks to 80 ms and the bias to a tick;"
                " default on a link with a cycle of its own: that cycle, FCI's 0.001)", type=float, metavar="S")
    add_set(p)


def _add_loop_arguments(p) -> None:
    config_flag(p, "--local-port", "link.gac.local_port", "local UDP port to bind (0: any)", type=port)
    config_flag(p, "--pacing", "loop.pacing", "robot: the robot is the clock; fixed_rate: the local clock", choices=["fixed_rate", "robot"])
    config_flag(p, "--stale-ticks", "loop.stale_ticks", "fault after N ticks without a new status", type=int, metavar="N")
    config_flag(p, "--gains", "policy.checkpoint", "base gain source: 'schedule' (the config's phases) or 'policy:PATH'", metavar="SOURCE")
    config_flag(p, "--policy-input", "policy.input", "what the runtime feeds the policy (must match it)", choices=["gcev", "cev"])
    config_flag(p, "--gain-port", "gain_channel.port", "gain channel UDP port (0: any free port)", type=int)
    config_flag(p, "--wait-for-gains", "gain_channel.wait_for_first_gain_s", "hold still before control until a gain packet arrives (up to S s)",
                type=float, metavar="S")
    config_flag(p, "--hmac-key-file", "gain_channel.hmac_key_file", "require HMAC-SHA256 with this key on gain packets", metavar="PATH")
    config_flag(p, "--record", "record.dir", "record episodes under DIR", metavar="DIR")
    p.add_argument("--rt", action="store_true", help="real-time: SCHED_FIFO (priority 80 unless --rt-priority) and locked "
                                                    "memory; a refusal by the OS is one warning line [config: loop.realtime]")
    config_flag(p, "--rt-priority", "loop.realtime.priority", "SCHED_FIFO priority 1..99", type=int, metavar="N")
    config_flag(p, "--rt-cpus", "loop.realtime.cpus", "pin the loop to these CPUs, e.g. 1 or 2,3", type=_cpus, metavar="LIST")
    p.add_argument("--no-gain-channel", action="store_true", help="do not open the gain channel")
    p.add_argument("--dry-run", action="store_true", help="stream-motion (do_motn_ctrl = 0) and franka (no motion "
                   "started): run the whole loop, nothing moves; report what would have been sent against the limits")
    p.add_argument("--record-auto", action="store_true", help="record every episode (else on RECORD_START)")
    p.add_argument("--paced", action="store_true", help="operator-paced: each episode holds still at its start pose until "
                                                       "the operator starts it (the tuner's space bar) [config: episode.paced]")
    p.add_argument("--episodes", type=nonneg_int, default=1, metavar="N", help="run N episodes (0: until Ctrl-C)")
    p.add_argument("--quiet", action="store_true", help="no progress lines, and only warnings and errors logged")
    p.add_argument("--meta", action="append", metavar="KEY=VALUE", help="extra metadata for recorded episodes (repeatable)")
    p.add_argument("--summary-json", metavar="PATH", help="write the outcome and loop timing as JSON at exit")
    p.add_argument("--events", metavar="PATH", help="JSON lines for a driving process: ready (gain port), one per episode")


def _cpus(value: str) -> list[int]:
    try:
        return [int(c) for c in value.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected CPU numbers separated by commas (e.g. 1 or 2,3), got {value!r}") from None


def _gains(value: str):
    if value == "schedule":
        return None
    if value.startswith("policy:") and len(value) > len("policy:"):
        return value[len("policy:"):]
    raise UsageError(f"--gains: expected 'schedule' or 'policy:PATH', got {value!r}")


def load_config(args):
    """The run config: file, then the flags, then --set; each checked by the schema as if written in the file."""
    from gac_runtime.runtime.config import load_run_config

    ov = overrides(args, {"gains": _gains})
    if getattr(args, "no_gain_channel", False):
        ov.append(Override("gain_channel.enabled", False, "--no-gain-channel"))
    if getattr(args, "hmac_key_file", None):
        ov.append(Override("gain_channel.hmac_key_env", None, "--hmac-key-file"))
    if getattr(args, "record_auto", False):
        ov.append(Override("record.auto", True, "--record-auto"))
    if getattr(args, "paced", False):
        ov.append(Override("episode.paced", True, "--paced"))
    if getattr(args, "rt", False):
        ov.append(Override("loop.realtime.lock_memory", True, "--rt"))
        if getattr(args, "rt_priority", None) is None:
            ov.append(Override("loop.realtime.priority", 80, "--rt"))
    cfg = load_run_config(args.config, ov)
    link = get_link(cfg.link.kind)  # --host/--port: the chosen link's
    given = [name for name in ("host", "port") if getattr(args, name, None) is not None]
    if given and not link.addressed:
        raise UsageError(f"--{given[0]}: link {link.name} has no robot address (it is {link.where(None)})")
    if "port" in given and link.fixed_port:
        raise UsageError(f"--port: link {link.name}'s robot listens on port {link.fixed_port} always; give --host")
    link_ov = [Override(f"link.{link.section}.robot_{name}", getattr(args, name), f"--{name}") for name in given]
    if getattr(args, "dry_run", False) and link.dry_run:  # the chosen link's own (refused below on a link without one)
        link_ov.append(Override(f"link.{link.section}.dry_run", True, "--dry-run"))
    if link_ov:
        ov += link_ov
        cfg = load_run_config(args.config, ov)
    period, source = getattr(args, "period", None), "--period"
    if (period is None and link.period_s is not None and cfg.controller.period_s != link.period_s
            and not any(o.key == "controller.period_s" for o in ov)):  # the robot's own cycle (FCI: 1 ms), unless set
        period, source = link.period_s, f"link {link.name}"
        ov.append(Override("controller.period_s", period, source))
        log.info("period_from_link", link=link.name, period_s=period)
    if period is not None:  # a shorter period keeps J519's 80 ms link timeout and one bias tick
        derived = [Override("ft.bias_duration_s", max(cfg.ft.bias_duration_s, period), source)]
        if getattr(args, "stale_ticks", None) is None:
            derived.append(Override("loop.stale_ticks", max(cfg.loop.stale_ticks, int(round(0.08 / period))), source))
        cfg = load_run_config(args.config, ov + derived)
    return cfg


DRY_BANNER = {"stream-motion": "DRY RUN (do_motn_ctrl = 0: nothing moves) ",
              "franka": "DRY RUN (no motion started: nothing is sent) ",
              "ur": "DRY RUN (no control script uploaded: nothing is sent) "}


def _meta(items) -> dict:
    """--meta KEY=VALUE: numbers stay numbers (seed=3 is 3), anything else is a string."""
    out = {}
    for kv in items or []:
        k, sep, v = kv.partition("=")
        if not sep or not k:
            raise UsageError(f"--meta: expected KEY=VALUE, got {kv!r}")
        for kind in (int, float):
            try:
                out[k] = kind(v)
                break
            except ValueError:
                continue
        else:
            out[k] = v
    return out


def run(args) -> int:
    from gac_runtime.control.task import load_task
    from gac_runtime.runtime import Progress, Runtime, make_robot

    cfg = load_config(args)
    link = get_link(cfg.link.kind)
    if args.dry_run and not link.dry_run:
        able = [k.name for k in LINKS.values() if k.dry_run]
        raise UsageError(f"--dry-run: only the {', '.join(able[:-1])} and {able[-1]} links have a "
                         f"dry run; link {cfg.link.kind} would move the arm")
    task = load_task(cfg.task)
    meta = _meta(args.meta)

    def show(p: Progress) -> None:
        print(f"t={p.t:5.2f}s  phase={p.phase:<9} depth={p.depth_m * 1e3:6.1f} mm  off-axis={p.lateral_m * 1e3:6.2f} mm  "
              f"|F|={p.force_n:6.1f} N  |e_G|=({abs(p.e_G[:3]).max() * 1e3:.1f} mm, {abs(p.e_G[3:]).max():.3f})", flush=True)

    robot = make_robot(cfg, task)
    runtime = Runtime(cfg, robot, task, progress=None if args.quiet else show)
    runtime.extra_meta = meta
    events = Events(args.events)
    try:
        server = runtime.open_gain_channel()
    except OSError as e:
        return fail(f"cannot bind the gain channel on {cfg.gain_channel.host}:{cfg.gain_channel.port}: {e.strerror}", EXIT_FAULT)
    where = link.where(getattr(cfg.link, link.section))
    if cfg.link.ft.source == "rdt":
        where += f", F/T rdt://{cfg.link.ft.host}:{cfg.link.ft.port}"
    source = f"policy {cfg.policy.checkpoint}" if cfg.policy.checkpoint else "schedule" + (
        f" ({cfg.robot.model}'s)" if cfg.robot.model in cfg.robot_schedules else "")
    channel = f"udp://{server.address[0]}:{server.address[1]}" if server is not None else "off"
    dry = link.dry_run and getattr(cfg.link, link.section).dry_run
    print(f"gac run: {DRY_BANNER.get(link.name, 'DRY RUN (nothing moves) ') if dry else ''}{cfg.controller.law.upper()} on task "
          f"{task.name} via {where}, period {cfg.controller.period_s * 1e3:g} ms, pacing {cfg.loop.pacing}, gains from "
          f"{source}, gain channel {channel}", flush=True)
    events.emit("ready", gain_port=None if server is None else server.address[1])

    def episode_done(i, ep) -> None:
        events.emit("episode", index=i, **ep.to_dict())
        if args.episodes != 1:
            print(f"episode {i}: {'success' if ep.success else 'failure'} ({ep.stop_reason}) {ep.message}; "
                  f"{ep.ticks} ticks, peak force {ep.peak_force_n:.1f} N", flush=True)

    try:
        summaries = runtime.run_episodes(None if args.episodes == 0 else args.episodes, episode_done)
    finally:
        robot.disconnect()
        events.close()
    s = summaries[-1]
    if len(summaries) > 1:
        print(f"episodes: {len(summaries)}, inserted {sum(x.success for x in summaries)}", flush=True)
    write_json(args.summary_json, s.to_dict() if len(summaries) == 1 else {**s.to_dict(), "episodes": [x.to_dict() for x in summaries]})
    t = f"{s.time_to_success_s:.2f} s" if s.time_to_success_s is not None else "-"
    outcome = "DRY RUN ENDED" if dry else "INSERTED" if s.success else "NOT INSERTED"
    print(
        f"{outcome} ({s.stop_reason}): {s.message}\n"
        f"  time to insert {t}, depth {s.final_depth_m * 1e3:.1f} mm, off axis {s.final_lateral_m * 1e3:.2f} mm, "
        f"peak contact force {s.peak_force_n:.1f} N\n"
        f"  loop: {s.ticks} ticks, {s.deadline_misses} deadline misses, tick compute p50/p99/max "
        f"{s.tick_compute_us['p50']:.0f}/{s.tick_compute_us['p99']:.0f}/{s.tick_compute_us['max']:.0f} us, "
        f"wake-up lateness p50/p99/max {s.wake_late_us['p50']:.0f}/{s.wake_late_us['p99']:.0f}/{s.wake_late_us['max']:.0f} us"
        + (f", status arrival to command p50/p99/max {s.reply_us['p50']:.0f}/{s.reply_us['p99']:.0f}/{s.reply_us['max']:.0f} us"
           if s.reply_us else ""),
        flush=True,
    )
    if dry:
        kinds = ("torque", "torque_rate") if "would_send_peak_torque_ratio" in s.link else ("velocity", "acceleration", "jerk")
        peaks = {k: s.link.get(f"would_send_peak_{k}_ratio", 0.0) for k in kinds}
        within = max(peaks.values()) <= 1.0
        whose, stops = ("the controller's tables", "the controller would alarm") if link.name == "stream-motion" else \
            ("the robot's limits", "the robot would stop in a reflex")
        print("DRY RUN: nothing moved. The stream it would have sent peaked at "
              + ", ".join(f"{k.replace('_', ' ')} {v:.3f}" for k, v in peaks.items())
              + f" of {whose} (1 = the limit): {'within them' if within else 'BEYOND them: ' + stops}", flush=True)
    if s.stop_reason == "signal" and runtime.stop_signal is not None:
        return 128 + int(runtime.stop_signal)  # the shell convention: 130 for SIGINT, 143 for SIGTERM
    failed = next((x.recording_error for x in summaries if x.recording_error), None)
    if failed is not None:
        print(f"gac run: {failed}; the run stopped after that episode ({len(summaries)} of "
              f"{args.episodes or 'unlimited'} run)", file=sys.stderr)
        return EXIT_FAULT
    if s.is_fault:
        print(f"gac run: fault: {s.message}", file=sys.stderr)
        return EXIT_FAULT
    if dry:  # its task cannot succeed (nothing moves): it passes when its stream stayed within the tables
        return EXIT_OK if within else EXIT_FAILED
    return EXIT_OK if s.success else EXIT_FAILED
