"""`gac teleop`: the terminal gain tuner (keys step K_p / K_R live, presets, recording, episode marks)."""

from __future__ import annotations

import sys

from gac_runtime.cli.common import EXIT_OK, channel_args, fail, hmac_key, shipped

NAME = "teleop"
HELP = "terminal tuner: step gains live, presets, recording, episode marks"
EXAMPLE = """example:
  gac run --episodes 0 --record data/mine &     then:   gac teleop      (x/X z/Z r/R, 1-9 presets, space records, q quits)
"""


def add_arguments(p) -> None:
    channel_args(p)
    p.add_argument("--config", metavar="PATH", help="tuner config (default: the shipped teleop.yaml)")
    p.add_argument("--runtime-config", metavar="PATH", help="runtime config, for the action mapping (default: the shipped runtime.yaml)")


def run(args) -> int:
    from gac_runtime.apps.teleop import TeleopConfig, TeleopModel, run_tui
    from gac_runtime.common.config import load
    from gac_runtime.runtime.config import load_run_config
    from gac_runtime.transport.gain_client import GainClient

    tcfg = load(shipped(args.config, "teleop.yaml"), TeleopConfig)
    mapping = load_run_config(args.runtime_config).controller.mapping.mapping()
    key = hmac_key(args)
    if not sys.stdin.isatty():
        return fail("gac teleop needs a terminal (use GainClient or `gac gains set` from scripts)")
    with GainClient(args.host, args.port, key) as c:
        run_tui(TeleopModel(c, mapping, tcfg))
    return EXIT_OK
