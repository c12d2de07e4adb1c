"""The `gac` command: one subcommand per job. `gac --help` lists them.

This is the only module that prints; everything else logs through structlog.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from gac_runtime import __version__
from gac_runtime.common import log as gac_log
from gac_runtime.common.config import ConfigError, load

REPO_ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = REPO_ROOT / "configs"

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_FAULT = 0, 1, 2, 3


def _schemas() -> dict:
    from gac_runtime.emulator.server import EmulatorProcessConfig
    from gac_runtime.runtime import RunConfig
    from gac_runtime.control.schema import DemoConfig
    from gac_runtime.control.task import TaskConfig

    from gac_runtime.apps.teleop import TeleopConfig

    return {"freespace": DemoConfig, "run": RunConfig, "emulator": EmulatorProcessConfig, "task": TaskConfig, "teleop": TeleopConfig}


def _fail(message: str, code: int = EXIT_USAGE) -> int:
    print(f"gac: error: {message}", file=sys.stderr)
    return code


def _override(section, **flags):
    """The config section with the command-line flags that were given (not None) put in."""
    given = {k: v for k, v in flags.items() if v is not None}
    return replace(section, **given) if given else section


def _write_json(path: str | None, payload: dict) -> None:
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(payload, indent=2, default=str) + "\n")


# ----------------------------------------------------------------------------- freespace


def cmd_freespace(args) -> int:
    from gac_runtime.apps.freespace import Progress, run_demo
    from gac_runtime.control.schema import DemoConfig

    cfg = load(args.config, DemoConfig)
    if args.law:
        cfg = replace(cfg, controller=replace(cfg.controller, law=args.law))

    def show(p: Progress) -> None:
        print(
            f"[{p.run:>11}] t={p.t:5.2f}s  |p-p_d|={p.err_p * 1e3:8.3f} mm  "
            f"angle(R_d^T R)={p.err_r:8.5f} rad  speed scale={p.scale:4.2f}",
            flush=True,
        )

    print(
        f"gac freespace: {cfg.controller.law.upper()} on {cfg.robot.model} in MuJoCo, start {list(cfg.start.position)} m / "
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
    return EXIT_OK if result.converged else EXIT_FAILED


# ----------------------------------------------------------------------------- emulator


def cmd_emulator(args) -> int:
    from gac_runtime.emulator.controller import EmulatedController
    from gac_runtime.emulator.server import EmulatorProcessConfig, EmulatorServer
    from gac_runtime.model.registry import get_robot
    from gac_runtime.control.task import load_task

    cfg = load(args.config, EmulatorProcessConfig)
    server = _override(cfg.server, port=args.port, host=args.host, mode=args.mode)
    controller_cfg = _override(cfg.controller, cycle_s=args.cycle, lockstep_timeout_s=args.lockstep_timeout,
                               watchdog_cycles=args.watchdog_cycles)
    task_name = args.task if args.task is not None else cfg.task
    task = None if task_name in (None, "none") else load_task(task_name)
    seed = cfg.seed if args.seed is None else args.seed
    controller = EmulatedController(get_robot(cfg.robot), controller_cfg, task, seed=seed)
    try:
        emu = EmulatorServer(controller, server, viewer=args.viewer)
    except OSError as e:
        return _fail(f"cannot bind UDP {server.host}:{server.port}: {e.strerror}", EXIT_FAULT)
    print(f"gac emulator: {cfg.robot} on udp://{emu.address[0]}:{emu.address[1]}, {server.mode}, "
          f"cycle {controller_cfg.cycle_s * 1e3:g} ms, task {task_name}", flush=True)
    summary = emu.serve(max_sessions=args.sessions, max_duration_s=args.duration)
    _write_json(args.summary_json, summary)
    c = summary["controller"]
    print(f"gac emulator: exit after {c['cycles']} cycles, {summary['sessions_done']} sessions; "
          f"commands valid {c['commands_valid']}, stale {c['commands_stale']}, missed cycles {c['cycles_missed']}; "
          f"watchdog stops {c['watchdog_stops']}, protective stops {c['protective_stops']}, error stops {c['error_stops']}; "
          f"bad packets {sum(v for k, v in summary['rx'].items() if k.endswith('Error'))}", flush=True)
    return EXIT_OK


# ----------------------------------------------------------------------------- run


def _load_run_config(args):
    from gac_runtime.runtime import RunConfig

    cfg = load(args.config, RunConfig)
    if getattr(args, "task", None):
        cfg = replace(cfg, task=args.task)
    if getattr(args, "law", None):
        cfg = replace(cfg, controller=replace(cfg.controller, law=args.law))
    if getattr(args, "link", None):
        cfg = replace(cfg, link=replace(cfg.link, kind=args.link))
    if getattr(args, "port", None) is not None:
        cfg = replace(cfg, link=replace(cfg.link, udp=replace(cfg.link.udp, robot_port=args.port)))
    if getattr(args, "host", None):
        cfg = replace(cfg, link=replace(cfg.link, udp=replace(cfg.link.udp, robot_host=args.host)))
    if getattr(args, "local_port", None) is not None:
        cfg = replace(cfg, link=replace(cfg.link, udp=replace(cfg.link.udp, local_port=args.local_port)))
    if getattr(args, "gain_port", None) is not None:
        cfg = replace(cfg, gain_channel=replace(cfg.gain_channel, port=args.gain_port))
    if getattr(args, "wait_for_gains", None) is not None:
        cfg = replace(cfg, gain_channel=replace(cfg.gain_channel, wait_for_first_gain_s=args.wait_for_gains))
    if getattr(args, "no_gain_channel", False):
        cfg = replace(cfg, gain_channel=replace(cfg.gain_channel, enabled=False))
    if getattr(args, "hmac_key_file", None):
        cfg = replace(cfg, gain_channel=replace(cfg.gain_channel, hmac_key_file=args.hmac_key_file, hmac_key_env=None))
    if getattr(args, "record", None):
        cfg = replace(cfg, record=replace(cfg.record, dir=args.record, auto=cfg.record.auto or args.record_auto))
    if getattr(args, "period", None):
        p = args.period
        cfg = replace(cfg, controller=replace(cfg.controller, period_s=p),
                      loop=replace(cfg.loop, period_s=p, stale_ticks=max(cfg.loop.stale_ticks, int(round(0.08 / p)))),
                      ft=replace(cfg.ft, bias_duration_s=max(cfg.ft.bias_duration_s, p)))
    if getattr(args, "gains", None):
        if args.gains == "schedule":
            cfg = replace(cfg, policy=replace(cfg.policy, checkpoint=None))
        elif args.gains.startswith("policy:"):
            cfg = replace(cfg, policy=replace(cfg.policy, checkpoint=args.gains[len("policy:"):]))
        else:
            raise ConfigError("--gains", "", f"expected 'schedule' or 'policy:PATH', got {args.gains!r}")
    if getattr(args, "policy_input", None):
        cfg = replace(cfg, policy=replace(cfg.policy, input=args.policy_input))
    if getattr(args, "stale_ticks", None) is not None:
        cfg = replace(cfg, loop=replace(cfg.loop, stale_ticks=args.stale_ticks))
    if getattr(args, "pacing", None):
        cfg = replace(cfg, loop=replace(cfg.loop, pacing=args.pacing))
    if getattr(args, "seed", None) is not None:
        cfg = replace(cfg, link=replace(cfg.link, sim=replace(cfg.link.sim, seed=args.seed)))
    return cfg


def cmd_run(args) -> int:
    from gac_runtime.runtime import FAULT_REASONS, Progress, Runtime, make_robot
    from gac_runtime.control.task import load_task

    cfg = _load_run_config(args)
    task = load_task(cfg.task)

    def show(p: Progress) -> None:
        print(
            f"t={p.t:5.2f}s  phase={p.phase:<9} depth={p.depth_m * 1e3:6.1f} mm  off-axis={p.lateral_m * 1e3:6.2f} mm  "
            f"|F|={p.force_n:6.1f} N  |e_G|=({abs(p.e_G[:3]).max() * 1e3:.1f} mm, {abs(p.e_G[3:]).max():.3f})",
            flush=True,
        )

    robot = make_robot(cfg, task)
    from gac_runtime.learning.policy import PolicyError

    try:
        runtime = Runtime(cfg, robot, task, progress=None if args.quiet else show)
    except PolicyError as e:
        return _fail(str(e))
    runtime.extra_meta = dict(kv.split("=", 1) for kv in (args.meta or []))
    try:
        server = runtime.open_gain_channel()
    except OSError as e:
        return _fail(f"cannot bind the gain channel on {cfg.gain_channel.host}:{cfg.gain_channel.port}: {e.strerror}", EXIT_FAULT)
    except ValueError as e:
        return _fail(str(e))
    where = f"udp://{cfg.link.udp.robot_host}:{cfg.link.udp.robot_port}" if cfg.link.kind == "udp" else "in-process robot"
    gains = f", gains udp://{server.address[0]}:{server.address[1]}" if server is not None else ""
    print(f"gac run: {cfg.controller.law.upper()} on task {task.name} via {where}, period {cfg.loop.period_s * 1e3:g} ms, "
          f"pacing {cfg.loop.pacing}{gains}", flush=True)
    def episode_line(i, ep) -> None:
        if args.episodes != 1:
            print(f"episode {i}: {'success' if ep.success else 'failure'} ({ep.stop_reason}) {ep.message}; "
                  f"{ep.ticks} ticks, peak force {ep.peak_force_n:.1f} N", flush=True)

    summaries = runtime.run_episodes(None if args.episodes == 0 else args.episodes, episode_line)
    robot.disconnect()
    s = summaries[-1]
    if len(summaries) > 1:
        print(f"episodes: {len(summaries)}, inserted {sum(x.success for x in summaries)}", flush=True)
    _write_json(args.summary_json, s.to_dict() if len(summaries) == 1 else {**s.to_dict(), "episodes": [x.to_dict() for x in summaries]})
    t = f"{s.time_to_success_s:.2f} s" if s.time_to_success_s is not None else "-"
    print(
        f"{'INSERTED' if s.success else 'NOT INSERTED'} ({s.stop_reason}): {s.message}\n"
        f"  time to insert {t}, depth {s.final_depth_m * 1e3:.1f} mm, off axis {s.final_lateral_m * 1e3:.2f} mm, "
        f"peak contact force {s.peak_force_n:.1f} N\n"
        f"  loop: {s.ticks} ticks, {s.deadline_misses} deadline misses, tick compute p50/p99/max "
        f"{s.tick_compute_us['p50']:.0f}/{s.tick_compute_us['p99']:.0f}/{s.tick_compute_us['max']:.0f} us, "
        f"wake-up lateness p50/p99/max {s.wake_late_us['p50']:.0f}/{s.wake_late_us['p99']:.0f}/{s.wake_late_us['max']:.0f} us",
        flush=True,
    )
    if s.stop_reason == "signal" and runtime.stop_signal is not None:
        return 128 + int(runtime.stop_signal)  # the shell convention: 130 for SIGINT, 143 for SIGTERM
    if s.stop_reason in FAULT_REASONS:
        print(f"gac run: fault: {s.message}", file=sys.stderr)
        return EXIT_FAULT
    return EXIT_OK if s.success else EXIT_FAILED


# ----------------------------------------------------------------------------- demo (two processes)


def cmd_demo(args) -> int:
    from gac_runtime.apps.procs import run_two_processes

    print(f"gac demo: starting the emulator ({args.mode}) and the runtime against it, task {args.task}", flush=True)
    cycles = max(1, int(round(args.link_timeout_ms / 8.0))) if args.link_timeout_ms else None
    rc, run, emu = run_two_processes(args.task, args.config, args.emulator_config, args.law, lambda s: print(s, flush=True),
                                     mode=args.mode, link_timeout_cycles=cycles)
    if emu is not None:
        c = emu["controller"]
        print(f"  emulator: {c['cycles']} cycles, commands valid {c['commands_valid']}, missed cycles {c['cycles_missed']}, "
              f"peak contact force (true) {c['peak_force_n']:.1f} N, protective stops {c['protective_stops']}", flush=True)
    _write_json(args.summary_json, {"run": run, "emulator": emu})
    print("RESULT:", "INSERTED" if run and run["success"] else "NOT INSERTED", flush=True)
    return rc


# ----------------------------------------------------------------------------- gains, dataset


def _key(args):
    from gac_runtime.transport.gain_protocol import load_key

    return load_key(getattr(args, "hmac_key_file", None), getattr(args, "hmac_key_env", None))


def cmd_gains_set(args) -> int:
    from gac_runtime.transport.gain_client import GainClient

    try:
        key = _key(args)
    except (OSError, ValueError) as e:
        return _fail(f"HMAC key: {e}")
    with GainClient(args.host, args.port, key) as c:
        c.subscribe(50)
        if args.defaults:
            seq = c.defaults()
        elif args.hold:
            seq = c.hold()
        else:
            if args.kp is None or args.kr is None:
                return _fail("gains set: give --kp and --kr (3 values each), or --hold / --defaults")
            seq = c.set(args.kp, args.kr, args.kd)
        t = c.wait_applied(seq, args.timeout)
    if t is None:
        return _fail(f"no telemetry confirming the gains from udp://{args.host}:{args.port} within {args.timeout:g} s "
                     "(runtime not running, wrong port, or the packet was rejected: check its counters)", EXIT_FAULT)
    fmt = lambda v: "[" + ", ".join(f"{x:.4g}" for x in v) + "]"  # noqa: E731
    print(f"accepted seq {t.last_gain_seq}; source {t.source}; requested kp {fmt(t.req_kp)} kr {fmt(t.req_kr)}")
    print(f"applied now kp {fmt(t.kp)} kr {fmt(t.kr)} kd {fmt(t.kd)}{' (clamped)' if t.flags & 1 else ''}"
          f"{' (slewing)' if t.flags & 2 else ''}")
    print("rejected so far: " + ", ".join(f"{k} {v}" for k, v in t.counters.items() if k not in ("accepted",)))
    return EXIT_OK


def cmd_dataset(args) -> int:
    from gac_runtime.data import dataset as D

    try:
        if args.action == "info":
            rep = D.verify(args.path)
            print(f"{args.path}: {rep['episodes']} episodes ({rep['successes']} successful, {rep['incomplete']} incomplete), "
                  f"{rep['records']} records")
            for e in rep["details"]:
                if "error" in e:
                    print(f"  {e['path']}: UNREADABLE: {e['error']}")
                else:
                    status = ("success" if e["success"] else "failure") if e["complete"] else "INCOMPLETE"
                    print(f"  {Path(e['path']).name}: {e['records']} records, {e['duration_s']:.2f} s, {status}")
            return EXIT_OK
        if args.action == "verify":
            rep = D.verify(args.path)
            print(json.dumps({k: v for k, v in rep.items() if k != "details"} | {"details": rep["details"]} if args.details else
                             {k: v for k, v in rep.items() if k != "details"}, indent=2))
            return EXIT_OK if rep["unreadable"] == 0 and rep["bad_crc"] == 0 else EXIT_FAILED
        src = Path(args.path)
        out = args.out or (str(src.with_suffix(".npz")) if src.is_file() else str(src) + ".npz")
        rep = D.export_npz(args.path, out, success_only=args.success_only)
        print(f"exported {rep['episodes']} episodes, {rep['samples']} samples to {rep['out']}")
        return EXIT_OK
    except D.DatasetError as e:
        return _fail(str(e))


def cmd_expert(args) -> int:
    from gac_runtime.common.config import load as load_cfg
    from gac_runtime.apps.expert import ScriptedExpert, run_expert
    from gac_runtime.transport.gain_client import GainClient
    from gac_runtime.runtime import RunConfig

    mapping = load_cfg(args.config, RunConfig).controller.mapping.mapping()
    try:
        key = _key(args)
    except (OSError, ValueError) as e:
        return _fail(f"HMAC key: {e}")
    with GainClient(args.host, args.port, key) as c:
        print(f"gac expert: scripted gains to udp://{args.host}:{args.port}, seed {args.seed}", flush=True)
        counts = run_expert(c, ScriptedExpert(seed=args.seed), mapping, rate_hz=args.rate, idle_exit_s=args.idle_exit)
    print(f"gac expert: sent {counts['gain_packets']} gain packets", flush=True)
    return EXIT_OK


def cmd_teleop(args) -> int:
    from gac_runtime.common.config import load as load_cfg
    from gac_runtime.transport.gain_client import GainClient
    from gac_runtime.runtime import RunConfig
    from gac_runtime.apps.teleop import TeleopConfig, TeleopModel, run_tui

    tcfg = load_cfg(args.config, TeleopConfig)
    mapping = load_cfg(args.runtime_config, RunConfig).controller.mapping.mapping()
    try:
        key = _key(args)
    except (OSError, ValueError) as e:
        return _fail(f"HMAC key: {e}")
    if not sys.stdin.isatty():
        return _fail("gac teleop needs a terminal (use GainClient or `gac gains set` from scripts)")
    with GainClient(args.host, args.port, key) as c:
        run_tui(TeleopModel(c, mapping, tcfg))
    return EXIT_OK


def cmd_collect(args) -> int:
    from gac_runtime.apps.collect import collect

    s = collect(args.task, args.episodes, args.workers, args.out, args.seed, args.config, args.law, args.period)
    _write_json(args.summary_json, s)
    print(f"collected {s['episodes']} episodes ({s['successes']} successful, {s['incomplete']} incomplete), "
          f"{s['samples']} samples in {s['wall_time_s']:.1f} s with {s['workers']} workers -> {s['out']}")
    if s.get("worker_errors"):
        for w, err in s["worker_errors"].items():
            print(f"worker {w} failed:\n{err}", file=sys.stderr)
        return EXIT_FAULT
    return EXIT_OK


def cmd_train(args) -> int:
    from gac_runtime.data.dataset import DatasetError
    from gac_runtime.learning.train import TrainConfig, train

    cfg = TrainConfig(input=args.input, hidden=tuple(args.hidden), lr=args.lr, batch=args.batch, max_epochs=args.epochs,
                      patience=args.patience, seed=args.seed, success_only=not args.all_episodes)
    plot = args.plot or str(Path(args.out).with_suffix(".png"))
    try:
        s = train(args.data, args.out, cfg, plot=plot)
    except (DatasetError, ValueError) as e:
        return _fail(str(e))
    _write_json(args.summary_json, s)
    print(f"trained {s['law'].upper()}+{'GCEV' if s['input'] == 'gcev' else 'CEV'} on {s['episodes']} episodes "
          f"({s['samples']} samples): validation MSE {s['initial_val_loss']:.4g} -> {s['best_val_loss']:.4g} "
          f"(best epoch {s['best_epoch']} of {s['epochs']}), {s['wall_time_s']:.1f} s -> {s['checkpoint']}, curves {plot}")
    return EXIT_OK


def cmd_eval(args) -> int:
    from gac_runtime.apps import evaluate as E
    from gac_runtime.learning.policy import PolicyError

    try:
        if args.sweep:
            if len(args.policy) != 1:
                return _fail("--sweep evaluates one policy: give one --policy")
            s = E.sweep(args.policy[0], args.sweep, args.trials, args.workers, args.seed, runtime_config=args.config)
            plot = args.plot or "sweep.png"
            E.sweep_plot(s, plot)
            E.write(s, args.summary_json)
            print(f"{s['method']}, hole tilted about {s['axis']}:")
            for a in s["angles_deg"]:
                r = s["results"][a]
                print(f"  {a:+7.1f} deg: {r['successes']}/{r['trials']}")
            print(f"plot: {plot}")
            return EXIT_OK
        tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
        s = E.evaluate(args.policy, tasks, args.trials, args.workers, args.seed, args.config, args.plot_trials)
    except (PolicyError, ValueError) as e:
        return _fail(str(e))
    plot = args.plot or "eval.png"
    E.bar_chart(s, plot)
    E.write(s, args.summary_json)
    print(E.markdown_table(s))
    print(f"\n{len(s['details'])} trials in {s['wall_time_s']:.0f} s; chart {plot}" + (f"; per-trial plots in {args.plot_trials}" if args.plot_trials else ""))
    return EXIT_OK


# ----------------------------------------------------------------------------- config, model


def cmd_config_check(args) -> int:
    schema = _schemas()[args.schema]
    cfg = load(args.path, schema)
    print(f"{args.path}: valid {schema.__name__}")
    if args.show:
        import yaml

        from gac_runtime.common.config import to_dict

        print(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    return EXIT_OK


def cmd_model(args) -> int:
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


# ----------------------------------------------------------------------------- parser


def _channel_args(p: argparse.ArgumentParser, port_help: str = "the runtime's gain channel port") -> None:
    """Where the runtime's gain channel is, and its HMAC key: the same for every client subcommand."""
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=60020, help=port_help)
    p.add_argument("--hmac-key-file", metavar="PATH")
    p.add_argument("--hmac-key-env", metavar="NAME")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gac", description="Geometric admittance control runtime.")
    p.add_argument("--version", action="version", version=f"gac_runtime {__version__}")
    p.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    p.add_argument("--log-json", metavar="PATH", help="also write every log event as a JSON line to PATH")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    d = sub.add_parser("demo", help="the main job: emulator (realtime) + runtime on a task, two processes")
    d.add_argument("--task", default="default")
    d.add_argument("--law", choices=["gac", "cac"])
    d.add_argument("--mode", choices=["realtime", "lockstep"], default="realtime")
    d.add_argument("--config", default=str(CONFIG_DIR / "runtime.yaml"), help="runtime config (default: %(default)s)")
    d.add_argument("--emulator-config", default=str(CONFIG_DIR / "emulator.yaml"))
    d.add_argument("--summary-json", metavar="PATH")
    d.add_argument("--link-timeout-ms", type=float, default=200.0,
                   help="runtime stale-state and emulator watchdog timeout for the demo (default %(default)s ms: a shared VM "
                        "freezes processes for up to ~150 ms; the configs keep J519's 80 ms; 0: the configs' values)")
    d.set_defaults(func=cmd_demo)

    e = sub.add_parser("emulator", help="the emulated robot behind the UDP protocol (a separate process)")
    e.add_argument("--config", default=str(CONFIG_DIR / "emulator.yaml"))
    e.add_argument("--task", help="task name or YAML path ('none': no hole); overrides the config")
    e.add_argument("--mode", choices=["realtime", "lockstep"])
    e.add_argument("--host")
    e.add_argument("--port", type=int)
    e.add_argument("--cycle", type=float, metavar="S", help="controller cycle, s (0.008 or 0.004 as J519)")
    e.add_argument("--seed", type=int)
    e.add_argument("--watchdog-cycles", type=int, metavar="N", help="watchdog stop after N cycles without a valid command")
    e.add_argument("--lockstep-timeout", type=float, metavar="S", help="lockstep: watchdog stop after S s without a command")
    e.add_argument("--sessions", type=int, metavar="N", help="exit after N sessions")
    e.add_argument("--duration", type=float, metavar="S", help="exit after S seconds")
    e.add_argument("--viewer", action="store_true", help="open the MuJoCo viewer (needs a display)")
    e.add_argument("--summary-json", metavar="PATH", help="write the counters as JSON at exit")
    e.set_defaults(func=cmd_emulator)

    r = sub.add_parser("run", help="the fixed-rate GAC loop on one task episode against a robot link")
    r.add_argument("--config", default=str(CONFIG_DIR / "runtime.yaml"))
    r.add_argument("--task", help="task name or YAML path; overrides the config")
    r.add_argument("--law", choices=["gac", "cac"])
    r.add_argument("--link", choices=["udp", "sim"], help="udp: the emulator/relay; sim: in-process robot")
    r.add_argument("--host")
    r.add_argument("--port", type=int, help="robot UDP port")
    r.add_argument("--local-port", type=int, help="local UDP port to bind (default: any)")
    r.add_argument("--pacing", choices=["fixed_rate", "robot"])
    r.add_argument("--stale-ticks", type=int, metavar="N", help="fault after N ticks without a new status")
    r.add_argument("--period", type=float, metavar="S", help="control period, s (controller and loop)")
    r.add_argument("--seed", type=int, help="start-pose seed of the in-process robot")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    r.add_argument("--gains", metavar="SOURCE", help="base gain source: 'schedule' (config) or 'policy:PATH' (a checkpoint)")
    r.add_argument("--policy-input", choices=["gcev", "cev"], help="what the runtime feeds the policy (must match it)")
    r.add_argument("--episodes", type=int, default=1, metavar="N", help="run N episodes (0: until Ctrl-C)")
    r.add_argument("--gain-port", type=int, help="gain channel UDP port (0: any free port)")
    r.add_argument("--no-gain-channel", action="store_true", help="do not open the gain channel")
    r.add_argument("--wait-for-gains", type=float, metavar="S", help="hold still before control until a gain packet arrives (up to S s)")
    r.add_argument("--hmac-key-file", metavar="PATH", help="require HMAC-SHA256 with this key on gain packets")
    r.add_argument("--record", metavar="DIR", help="record episodes under DIR")
    r.add_argument("--record-auto", action="store_true", help="record every episode (else on RECORD_START)")
    r.add_argument("--meta", action="append", metavar="KEY=VALUE", help="extra metadata for recorded episodes")
    r.add_argument("--summary-json", metavar="PATH", help="write the outcome and loop timing as JSON at exit")
    r.set_defaults(func=cmd_run)

    f = sub.add_parser("freespace", help="in-process free-space closed loop + left-invariance check")
    f.add_argument("--config", default=str(CONFIG_DIR / "freespace.yaml"))
    f.add_argument("--law", choices=["gac", "cac"])
    f.add_argument("--summary-json", metavar="PATH")
    f.set_defaults(func=cmd_freespace)

    gs = sub.add_parser("gains", help="live gains of a running runtime")
    gsub = gs.add_subparsers(dest="gains_command", metavar="ACTION", required=True)
    gset = gsub.add_parser("set", help="send one gain command and print what the runtime applies")
    gset.add_argument("--kp", type=float, nargs=3, metavar="N/M")
    gset.add_argument("--kr", type=float, nargs=3, metavar="NM/RAD")
    gset.add_argument("--kd", type=float, nargs=6, metavar="D", help="damping override (else 8 sqrt(K))")
    gset.add_argument("--hold", action="store_true", help="freeze the gains now applied")
    gset.add_argument("--defaults", action="store_true", help="hand the gains back to the schedule/policy")
    _channel_args(gset)
    gset.add_argument("--timeout", type=float, default=2.0)
    gset.set_defaults(func=cmd_gains_set)

    ex = sub.add_parser("expert", help="the scripted expert: gains from e_G over the gain channel")
    _channel_args(ex)
    ex.add_argument("--seed", type=int, default=0, help="seed of the expert's action noise")
    ex.add_argument("--rate", type=float, default=1000.0, help="telemetry rate to ask for, Hz")
    ex.add_argument("--idle-exit", type=float, metavar="S", help="exit after S seconds without telemetry")
    ex.add_argument("--config", default=str(CONFIG_DIR / "runtime.yaml"), help="runtime config (for the action mapping)")
    ex.set_defaults(func=cmd_expert)

    tp = sub.add_parser("teleop", help="terminal tuner: step gains live, presets, recording, episode marks")
    _channel_args(tp)
    tp.add_argument("--config", default=str(CONFIG_DIR / "teleop.yaml"))
    tp.add_argument("--runtime-config", default=str(CONFIG_DIR / "runtime.yaml"), help="for the action mapping")
    tp.set_defaults(func=cmd_teleop)

    co = sub.add_parser("collect", help="collect expert demonstrations: lockstep emulators, recording runtimes")
    co.add_argument("--task", default="default")
    co.add_argument("--episodes", type=int, default=10)
    co.add_argument("--workers", type=int, default=2)
    co.add_argument("--out", required=True, help="dataset directory")
    co.add_argument("--seed", type=int, default=0, help="worker w uses seed + 1000 w")
    co.add_argument("--law", choices=["gac", "cac"])
    co.add_argument("--period", type=float, metavar="S", help="control period and robot cycle, s (default: the config's)")
    co.add_argument("--config", default=str(CONFIG_DIR / "runtime.yaml"))
    co.add_argument("--summary-json", metavar="PATH")
    co.set_defaults(func=cmd_collect)

    tr = sub.add_parser("train", help="behaviour cloning of the gain schedule from recorded demonstrations")
    tr.add_argument("--data", action="append", required=True, metavar="DIR", help="dataset directory (repeatable)")
    tr.add_argument("--input", choices=["gcev", "cev"], default="gcev", help="policy input: e_G (gcev) or e_C (cev)")
    tr.add_argument("--out", required=True, help="checkpoint path (.pt)")
    tr.add_argument("--hidden", type=int, nargs="+", default=[128, 128, 128])
    tr.add_argument("--lr", type=float, default=1e-3)
    tr.add_argument("--batch", type=int, default=1024)
    tr.add_argument("--epochs", type=int, default=200, help="at most this many (early stopping)")
    tr.add_argument("--patience", type=int, default=15)
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--all-episodes", action="store_true", help="train on failed episodes too")
    tr.add_argument("--plot", help="loss curves PNG (default: OUT.png)")
    tr.add_argument("--summary-json", metavar="PATH")
    tr.set_defaults(func=cmd_train)

    ev = sub.add_parser("eval", help="transfer study: success per task and method, or a tilt sweep")
    ev.add_argument("--policy", action="append", required=True, metavar="PATH", help="checkpoint (repeatable: one per method)")
    ev.add_argument("--tasks", default="default,case1,case2,case3,hw_case1,hw_case2")
    ev.add_argument("--trials", type=int, default=10)
    ev.add_argument("--workers", type=int, default=2)
    ev.add_argument("--seed", type=int, default=1000, help="trial i of every task uses start seed SEED + i")
    ev.add_argument("--sweep", metavar="AXIS:START:STOP:STEP", help="one method over hole tilts, e.g. x:-135:135:15")
    ev.add_argument("--plot", help="bar chart / sweep PNG (default: eval.png / sweep.png)")
    ev.add_argument("--plot-trials", metavar="DIR", help="record every trial and plot e_G, gains, wrench per trial")
    ev.add_argument("--config", default=str(CONFIG_DIR / "runtime.yaml"))
    ev.add_argument("--summary-json", metavar="PATH")
    ev.set_defaults(func=cmd_eval)

    ds = sub.add_parser("dataset", help="recorded demonstration datasets")
    ds.add_argument("action", choices=["info", "verify", "export"])
    ds.add_argument("path", help="dataset directory (or one .gacrec file)")
    ds.add_argument("--out", help="export: .npz path (default: PATH.npz)")
    ds.add_argument("--success-only", action="store_true", help="export: successful episodes only")
    ds.add_argument("--details", action="store_true", help="verify: per-episode details")
    ds.set_defaults(func=cmd_dataset)

    c = sub.add_parser("config", help="configuration files")
    csub = c.add_subparsers(dest="config_command", metavar="ACTION", required=True)
    cc = csub.add_parser("check", help="validate a YAML file against its schema")
    cc.add_argument("path")
    cc.add_argument("--schema", default="run", choices=sorted(_schemas()))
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
        return EXIT_USAGE
    gac_log.configure(args.log_level, args.log_json)
    try:
        return args.func(args)
    except ConfigError as e:
        return _fail(str(e))
    except KeyboardInterrupt:
        return _fail("interrupted", 130)


if __name__ == "__main__":
    sys.exit(main())
