"""`gac expert`: the paper's scripted expert, scheduling gains from e_G over the gain channel."""

from __future__ import annotations

from gac_runtime.cli.common import EXIT_OK, channel_args, config_arg, hmac_key, positive_float

NAME = "expert"
HELP = "the scripted expert: gains from e_G over the gain channel"
EXAMPLE = """example:
  gac run --episodes 0 --record data/mine --record-auto &   then:   gac expert --seed 0
"""


def add_arguments(p) -> None:
    channel_args(p)
    p.add_argument("--seed", type=int, default=0, help="seed of the expert's action noise")
    p.add_argument("--rate", type=positive_float, default=1000.0, help="telemetry rate to ask for, Hz")
    p.add_argument("--idle-exit", type=positive_float, metavar="S", help="exit after S seconds without telemetry")
    config_arg(p, "runtime.yaml", "runtime config (for the action mapping)")


def run(args) -> int:
    from gac_runtime.apps.expert import ScriptedExpert, run_expert
    from gac_runtime.runtime.config import load_run_config
    from gac_runtime.transport.gain_client import GainClient

    mapping = load_run_config(args.config).controller.mapping.mapping()
    key = hmac_key(args)
    with GainClient(args.host, args.port, key) as c:
        print(f"gac expert: scripted gains to udp://{args.host}:{args.port}, seed {args.seed}", flush=True)
        counts = run_expert(c, ScriptedExpert(seed=args.seed), mapping, rate_hz=args.rate, idle_exit_s=args.idle_exit)
    print(f"gac expert: sent {counts['gain_packets']} gain packets", flush=True)
    return EXIT_OK
