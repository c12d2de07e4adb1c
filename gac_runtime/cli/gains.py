"""`gac gains set|release`: one gain command to a running runtime, and what it applies.

A set persists until replaced or released (as dynamic_reconfigure or `ros2 param set` gains do); `--lease` sends it as a
streaming tuner does, expiring to the safe gains when no packet renews it."""

from __future__ import annotations

from gac_runtime.cli.common import EXIT_FAULT, EXIT_OK, channel_args, fail, hmac_key, positive_float

NAME = "gains"
HELP = "live gains of a running runtime"
EXAMPLE = """examples:
  gac gains set --kp 800 800 300 --kr 150 150 150    applied until replaced or released
  gac gains set --kp 800 800 300 --kr 150 150 150 --lease   expires to the safe gains after the channel's timeout
  gac gains set --hold            freeze the gains now applied (until released)
  gac gains release               hand the gains back to the schedule / policy (same as set --defaults)
"""


def add_arguments(p) -> None:
    sub = p.add_subparsers(dest="gains_command", metavar="ACTION", required=True)
    s = sub.add_parser("set", help="send one gain command and print what the runtime applies", epilog=EXAMPLE,
                       formatter_class=p.formatter_class)
    s.add_argument("--kp", type=positive_float, nargs=3, metavar="N/M", help="translational stiffness K_p, tool axes")
    s.add_argument("--kr", type=positive_float, nargs=3, metavar="NM/RAD", help="rotational stiffness K_R")
    s.add_argument("--kd", type=positive_float, nargs=6, metavar="D", help="damping override (else 8 sqrt(K))")
    s.add_argument("--hold", action="store_true", help="freeze the gains now applied")
    s.add_argument("--defaults", action="store_true", help="hand the gains back to the schedule/policy (gac gains release)")
    s.add_argument("--lease", action="store_true", help="a lease, as a streaming tuner sends: the gains expire to the safe "
                                                       "gains after gain_channel.timeout_s without another packet "
                                                       "(default: they stay until replaced or released)")
    channel_args(s)
    s.add_argument("--timeout", type=positive_float, default=2.0, help="wait this long (s) for the runtime's confirmation")
    r = sub.add_parser("release", help="hand the gains back to the runtime's base source (schedule or policy)",
                       epilog=EXAMPLE, formatter_class=p.formatter_class)
    channel_args(r)
    r.add_argument("--timeout", type=positive_float, default=2.0, help="wait this long (s) for the runtime's confirmation")


def run(args) -> int:
    from gac_runtime.transport import gain_protocol as GP
    from gac_runtime.transport.gain_client import GainClient

    release = args.gains_command == "release" or args.defaults
    if not release and not args.hold and (args.kp is None or args.kr is None):
        return fail("gains set: give --kp and --kr (3 values each), or --hold / --defaults (or: gac gains release)")
    key = hmac_key(args)
    persist = not getattr(args, "lease", False)
    with GainClient(args.host, args.port, key) as c:
        c.join(args.timeout)  # the runtime's session first: a runtime with a key takes no GAIN without it
        if release:
            seq = c.defaults()
        elif args.hold:
            seq = c.hold(persist=persist)
        else:
            seq = c.set(args.kp, args.kr, args.kd, persist=persist)
        t = c.wait_applied(seq, args.timeout)
    if t is None:
        return fail(f"no telemetry confirming the gains from udp://{args.host}:{args.port} within {args.timeout:g} s "
                    "(runtime not running, wrong port, or the packet was rejected: check its counters)", EXIT_FAULT)
    fmt = lambda v: "[" + ", ".join(f"{x:.4g}" for x in v) + "]"  # noqa: E731
    print(f"accepted seq {t.last_gain_seq}; source {t.source}; requested kp {fmt(t.req_kp)} kr {fmt(t.req_kr)}")
    print(f"applied now kp {fmt(t.kp)} kr {fmt(t.kr)} kd {fmt(t.kd)}{' (clamped)' if t.flags & 1 else ''}"
          f"{' (slewing)' if t.flags & 2 else ''}")
    if t.source in ("udp", "hold"):
        print("on a lease: they expire to the safe gains when no packet renews them" if t.flags & GP.TelemetryFlags.LEASE
              else "held until replaced, or released with: gac gains release")
    print("rejected so far: " + ", ".join(f"{k} {v}" for k, v in t.counters.items() if k not in ("accepted",)))
    return EXIT_OK
