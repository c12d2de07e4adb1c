"""`gac eval`: the transfer study (success per task and method), or one method over hole tilts."""

from __future__ import annotations

from gac_runtime.cli.common import (EXIT_OK, backend_args, check_tasks, fail, positive_float, positive_int, robot_choice,
                                    shipped, tasks_arg)

NAME = "eval"
HELP = "transfer study: success per task and method, or a tilt sweep"
EXAMPLE = """examples:
  gac eval --policy gac_gcev.pt --policy cac_cev.pt --tasks default,case1,case2,case3 --trials 50 --summary-json eval.json
  gac eval --policy gac_gcev.pt --sweep x:-135:135:15 --trials 10
  gac eval --policy gac_gcev.pt --tasks case1 --trials 100 --workers 16 --backend ray --address 10.0.0.5:6379
"""


def add_arguments(p) -> None:
    p.add_argument("--policy", action="append", required=True, metavar="PATH", help="checkpoint (repeatable: one per method)")
    p.add_argument("--tasks", type=tasks_arg, default="default,case1,case2,case3,hw_case1,hw_case2", help="comma-separated tasks")
    p.add_argument("--trials", type=positive_int, default=10, help="trials per task and method")
    p.add_argument("--workers", type=positive_int, default=2, help="worker processes")
    p.add_argument("--seed", type=int, default=1000, help="trial i of every task uses start seed SEED + i")
    p.add_argument("--sweep", metavar="AXIS:START:STOP:STEP", help="one method over hole tilts, e.g. x:-135:135:15")
    p.add_argument("--plot", help="bar chart / sweep PNG (default: eval.png / sweep.png)")
    p.add_argument("--plot-trials", metavar="DIR", help="record every trial and plot e_G, gains, wrench per trial")
    p.add_argument("--config", metavar="PATH", help="runtime config (default: the shipped runtime.yaml)")
    robot_choice(p)
    p.add_argument("--period", type=positive_float, metavar="S", help="a torque law's control period and the arm's cycle, s "
                   "(default: the period the policy's demonstrations ran at, as its checkpoint keeps it; else the "
                   "paper's 0.002)")
    p.add_argument("--summary-json", metavar="PATH", help="write the results as JSON")
    backend_args(p)


def run(args) -> int:
    from gac_runtime.apps import evaluate as E
    from gac_runtime.apps.plots import bar_chart, sweep_plot
    from gac_runtime.runtime.config import load_run_config

    config = str(shipped(args.config, "runtime.yaml"))
    arm = {"robot.model": args.robot} if args.robot else {}
    load_run_config(config, {"link.kind": "sim", **arm})  # a bad config is one line here, before any worker starts
    #                                                        (trials run in-process, on the emulated arm)
    if args.sweep:
        if len(args.policy) != 1:
            return fail("--sweep evaluates one policy: give one --policy")
        s = E.sweep(args.policy[0], args.sweep, args.trials, args.workers, args.seed, runtime_config=config,
                    backend=args.backend, address=args.address, robot=args.robot, torque_period_s=args.period)
        plot = args.plot or "sweep.png"
        sweep_plot(s, plot)
        E.write(s, args.summary_json)
        print(f"{s['method']}, hole tilted about {s['axis']}:")
        for a in s["angles_deg"]:
            r = s["results"][a]
            print(f"  {a:+7.1f} deg: {r['successes']}/{r['trials']}")
        print(f"plot: {plot}")
        return EXIT_OK
    tasks = args.tasks if isinstance(args.tasks, list) else tasks_arg(args.tasks)
    if not tasks:
        return fail("--tasks: expected one or more comma-separated task names")
    check_tasks(tasks)
    s = E.evaluate(args.policy, tasks, args.trials, args.workers, args.seed, config, args.plot_trials,
                   backend=args.backend, address=args.address, torque_period_s=args.period, robot=args.robot)
    plot = args.plot or "eval.png"
    bar_chart(s, plot)
    E.write(s, args.summary_json)
    print(E.markdown_table(s))
    print(f"\n{len(s['details'])} trials in {s['wall_time_s']:.0f} s; chart {plot}" + (f"; per-trial plots in {args.plot_trials}" if args.plot_trials else ""))
    return EXIT_OK
