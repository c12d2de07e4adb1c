"""The `gac` command: one module per subcommand (``gac --help`` lists them). The only layer that prints.

A ``GacError`` (a user's mistake, a bad file, a refused link) is one line on stderr and its exit code (2, or 3
for a fault); anything else is a bug: its traceback, then one line, exit 4 (never 1, which says a task was not done).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback

from gac_runtime import __version__
from gac_runtime.cli.common import EXIT_BUG, Formatter, Parser, check_outputs, fail, global_flags

COMMANDS = ("demo", "emulator", "run", "freespace", "gains", "expert", "teleop", "collect", "train", "eval", "dataset",
            "config", "model", "teach", "ft_calibrate", "reproduce")


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The `gac` parser. Given the command line, only the command it names is imported (each command's module
    imports what it needs: `gac dataset` never loads numba or MuJoCo); else (``gac --help``, a mistyped command) every
    command's."""
    p = Parser(prog="gac", description="Geometric admittance control runtime.", formatter_class=Formatter)
    p.add_argument("--version", action="version", version=f"gac_runtime {__version__}")
    global_flags(p, top=True)
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    chosen = _command_named(argv) if argv is not None else None
    for name in (chosen,) if chosen else COMMANDS:
        mod = importlib.import_module(f"gac_runtime.cli.{name}")
        sp = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP[:1].upper() + mod.HELP[1:] + ".",
                            epilog=mod.EXAMPLE, formatter_class=Formatter)
        global_flags(sp, top=False)
        mod.add_arguments(sp)
        sp.set_defaults(func=mod.run)
    return p


def _command_named(argv: list[str]) -> str | None:
    """The module of the command ``argv`` names after the global flags, or None (none, or not one of COMMANDS)."""
    pre = argparse.ArgumentParser(add_help=False, exit_on_error=False)
    global_flags(pre, top=True)
    try:
        _, rest = pre.parse_known_args(argv)
    except argparse.ArgumentError:  # a bad global flag: the whole parser says what is wrong
        return None
    name = rest[0].replace("-", "_") if rest else ""
    return name if name in COMMANDS else None


def main(argv: list[str] | None = None) -> int:
    from gac_runtime.common import log as gac_log
    from gac_runtime.common.errors import GacError

    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        gac_log.configure(args.log_level or ("warning" if getattr(args, "quiet", False) else "info"), args.log_json)
    except OSError as e:
        return fail(f"--log-json: cannot write {args.log_json}: {e.strerror}")
    why = check_outputs(args)  # outputs checked before any work: nothing is done for a path that cannot take it
    if why:
        return fail(why)
    try:
        return args.func(args)
    except GacError as e:
        return fail(str(e), e.exit_code)
    except KeyboardInterrupt:
        return fail("interrupted", 130)
    except BrokenPipeError:  # the reader went away (`gac model | head`): nothing left to say, and nowhere to say it
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except Exception as e:  # noqa: BLE001 - a bug: its traceback for the report, and an exit code of its own
        traceback.print_exc()
        return fail(f"internal error ({type(e).__name__}: {e}): a bug in gac_runtime {__version__}; the traceback above "
                    "says where", EXIT_BUG)


if __name__ == "__main__":
    sys.exit(main())
