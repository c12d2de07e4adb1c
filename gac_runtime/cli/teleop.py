"""`gac teleop`: the live gain tuner — in the terminal (keys), or in a browser with `--web` (sliders, plots)."""

from __future__ import annotations

import sys
import time

from gac_runtime.cli.common import EXIT_OK, channel_args, config_flag, fail, hmac_key, overrides, port, shipped

NAME = "teleop"
HELP = "live gain tuner: terminal keys, or a browser page with --web"
EXAMPLE = """examples:
  gac run --episodes 0 --record data/mine &     then:   gac teleop      (x/X z/Z r/R, 1-9 presets, space records, q quits)
  gac run --paced --episodes 10 --record data/mine &    then:   gac teleop --web    (open the address it prints)
"""


def add_arguments(p) -> None:
    channel_args(p)
    p.add_argument("--config", metavar="PATH", help="tuner config (default: the shipped teleop.yaml)")
    p.add_argument("--runtime-config", metavar="PATH", help="runtime config, for the action mapping (default: the shipped runtime.yaml)")
    p.add_argument("--web", action="store_true", help="serve the browser tuner instead of the terminal one "
                                                      "(needs the [web] extra: pip install 'gac_runtime[web]')")
    config_flag(p, "--web-host", "web.host", "the page's address; anything but loopback lets other machines try the token")
    config_flag(p, "--web-port", "web.port", "the page's port (0: any free one)", type=port)


def run(args) -> int:
    from gac_runtime.apps.teleop import TeleopConfig, TeleopModel, run_tui
    from gac_runtime.common.config import load_with
    from gac_runtime.runtime.config import load_run_config
    from gac_runtime.transport.gain_client import GainClient

    tcfg = load_with(shipped(args.config, "teleop.yaml"), TeleopConfig, overrides(args))
    mapping = load_run_config(args.runtime_config).controller.mapping.mapping()
    key = hmac_key(args)
    if not args.web:
        if not sys.stdin.isatty():
            return fail("gac teleop needs a terminal (use --web for the browser tuner, GainClient or `gac gains set` from scripts)")
        with GainClient(args.host, args.port, key) as c:
            run_tui(TeleopModel(c, mapping, tcfg))
        return EXIT_OK
    try:
        from gac_runtime.apps.webtuner import WebTuner
    except ImportError as e:
        return fail(f"gac teleop --web needs the [web] extra ({e.name} is missing): pip install 'gac_runtime[web]'")
    with GainClient(args.host, args.port, key) as c:
        try:
            tuner = WebTuner(TeleopModel(c, mapping, tcfg), tcfg.web)
        except OSError as e:
            return fail(f"--web-port: cannot serve on {tcfg.web.host}:{tcfg.web.port}: {e.strerror} "
                        "(another tuner running? --web-port 0 takes any free port)")
        with tuner:
            print(f"gac teleop --web: open {tuner.url}", flush=True)
            print(f"  (gain channel udp://{args.host}:{args.port}; Ctrl-C stops the tuner, its lease then expires)", flush=True)
            try:
                while True:
                    time.sleep(3600)
            except KeyboardInterrupt:
                pass
    return EXIT_OK
