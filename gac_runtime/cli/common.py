"""What every `gac` command shares: exit codes, the one-line error, typed flag values, flags as config overrides."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from gac_runtime.common.config import Override, parse_set

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_FAULT, EXIT_BUG = 0, 1, 2, 3, 4  # 1: the task not done; 4: a bug (traceback)


def fail(message: str, code: int = EXIT_USAGE) -> int:
    print(f"gac: error: {message}", file=sys.stderr)
    return code


# output flags checked before any command's work starts (attribute -> flag, file or folder); --out is checked for the
# commands in OUT_KIND, as the file or the folder each writes
OUTPUTS = {"summary_json": ("--summary-json", "file"), "events": ("--events", "file")}
OUT_KIND = {"collect": "dir", "reproduce": "dir", "train": "file", "teach": "file", "ft-calibrate": "file"}


def check_output(flag: str, path: str, kind: str = "file") -> str | None:
    """Why ``path`` cannot take a command's output (a file, or a folder), in one line; None if it can. Checked before
    the work starts, so that nothing is trained, run or collected for an output that cannot be written."""
    p = Path(path)
    if str(path).startswith("/dev/fd/") or p.is_char_device() or p.is_fifo():
        return None  # a pipe or a terminal: written to, never created
    if kind == "file" and p.is_dir():
        return f"{flag} {path}: is a folder; give a file path"
    if kind == "dir" and p.exists() and not p.is_dir():
        return f"{flag} {path}: is a file; give a folder (it is created if missing)"
    for parent in [p.parent, *p.parent.parents] if kind == "file" else [p, *p.parents]:
        if parent.exists():
            if not parent.is_dir():
                return f"{flag} {path}: {parent} is a file, not a folder; give a path under a folder"
            if not os.access(parent, os.W_OK | os.X_OK):
                return f"{flag} {path}: cannot write in {parent} (permission denied)"
            return None
    return None


def check_outputs(args) -> str | None:
    """The first output flag of ``args`` that cannot be written, in one line (None: all can)."""
    for attr, (flag, kind) in OUTPUTS.items():
        if getattr(args, attr, None):
            why = check_output(flag, getattr(args, attr), kind)
            if why:
                return why
    out = getattr(args, "out", None)
    if out and args.command in OUT_KIND:
        return check_output("--out", out, OUT_KIND[args.command])
    if out and args.command == "dataset" and getattr(args, "action", None) in ("export", "plot", "render"):
        return check_output("--out", out, "dir" if args.action == "export" and args.format == "lerobot" else "file")
    if getattr(args, "mp4", None):
        return check_output("--mp4", args.mp4, "file")
    return None


def write_json(path: str | None, payload: dict) -> None:
    """The summary file; a write error is one line on stderr (the outcome stands: the caller's exit code is kept)."""
    if path:
        try:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            Path(path).write_text(json.dumps(payload, indent=2, default=str) + "\n")
        except OSError as e:
            print(f"gac: error: cannot write {path}: {e.strerror or e}", file=sys.stderr)


class Events:
    """JSON lines for a process that drives this one (``--events PATH``; PATH may be /dev/fd/N of a pipe)."""

    def __init__(self, path: str | None):
        self.f = open(path, "w", buffering=1) if path else None  # noqa: SIM115 - lives as long as the command

    def emit(self, event: str, **fields) -> None:
        if self.f is not None:
            self.f.write(json.dumps({"event": event, **fields}, default=str) + "\n")

    def close(self) -> None:
        if self.f is not None:
            self.f.close()


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (what was wrong, where to look), exit 2."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class Formatter(argparse.RawDescriptionHelpFormatter):
    """Every flag's help ends in its default (config-backed flags say which key they set)."""

    def _get_help_string(self, action):
        h = action.help or ""
        if "%(default)" in h or action.default in (None, False, argparse.SUPPRESS) or not action.option_strings:
            return h
        return f"{h} (default: %(default)s)"


# ----------------------------------------------------------------------------- typed flag values


def _number(kind: type, check: Callable[[Any], bool], what: str):
    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not check(v):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return v

    parse.__name__ = what
    return parse


positive_int = _number(int, lambda v: v > 0, "an integer > 0")
nonneg_int = _number(int, lambda v: v >= 0, "an integer >= 0")
positive_float = _number(float, lambda v: v > 0 and v < float("inf"), "a number > 0")
nonneg_float = _number(float, lambda v: v >= 0 and v < float("inf"), "a number >= 0")
port = _number(int, lambda v: 0 <= v <= 65535, "a port number 0..65535")


# ----------------------------------------------------------------------------- flags as config overrides


def config_flag(p: argparse.ArgumentParser, flag: str, key: str, help: str, **kw) -> None:
    """A flag that sets config key ``key``: its value goes into the config before the schema's checks."""
    p.add_argument(flag, dest=_dest(flag), help=f"{help} [config: {key}]", default=None, **kw)
    p.set_defaults(**{f"_key_{_dest(flag)}": key})


def robot_flag(p: argparse.ArgumentParser, key: str = "robot.model") -> None:
    """``--robot``: the arm model by name, into config key ``key`` (the registry loaded here: only a command that
    drives an arm asks for it)."""
    from gac_runtime.model.registry import ROBOTS

    config_flag(p, "--robot", key, "the arm model: " + ", ".join(sorted(ROBOTS)), choices=sorted(ROBOTS))


def robot_choice(p: argparse.ArgumentParser) -> None:
    """``--robot``: the arm model by name, as a plain value (for a command that hands it on to the processes or
    trials it starts)."""
    from gac_runtime.model.registry import ROBOTS

    p.add_argument("--robot", choices=sorted(ROBOTS), help="the arm model (default: the runtime config's): "
                   + ", ".join(sorted(ROBOTS)))


def _dest(flag: str) -> str:
    return flag.lstrip("-").replace("-", "_")


def _set(text: str) -> Override:
    from gac_runtime.common.errors import ConfigError

    try:
        return parse_set(text)
    except ConfigError as e:
        raise argparse.ArgumentTypeError(e.message) from None


def add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", dest="set_", action="append", metavar="KEY.PATH=VALUE", type=_set, default=[],
                   help="set any config key (repeatable; VALUE is YAML), e.g. --set loop.pacing=robot")


def overrides(args: argparse.Namespace, transform: dict[str, Callable[[Any], Any]] | None = None) -> list[Override]:
    """The overrides the given flags stand for, in command-line order of kind: flags first, then --set."""
    out = []
    for name, key in vars(args).items():
        if not name.startswith("_key_"):
            continue
        dest = name[len("_key_"):]
        value = getattr(args, dest, None)
        if value is None:
            continue
        if transform and dest in transform:
            value = transform[dest](value)
        out.append(Override(key, value, "--" + dest.replace("_", "-")))
    return out + list(getattr(args, "set_", []))


def global_flags(p: argparse.ArgumentParser, top: bool) -> None:
    """--log-level / --log-json: before the subcommand or after it."""
    default = None if top else argparse.SUPPRESS  # None: info, or warning with a command's --quiet
    p.add_argument("--log-level", choices=["debug", "info", "warning", "error"], default=default,
                   help="log events at this level and above, on stderr (default: info; warning with --quiet)")
    p.add_argument("--log-json", metavar="PATH", default=None if top else argparse.SUPPRESS,
                   help="also write every log event as a JSON line to PATH")


def channel_args(p: argparse.ArgumentParser, port_help: str = "the runtime's gain channel port") -> None:
    """Where the runtime's gain channel is, and its HMAC key: the same for every client subcommand."""
    p.add_argument("--host", default="127.0.0.1", help="the runtime's host")
    p.add_argument("--port", type=port, default=60020, help=port_help)
    p.add_argument("--hmac-key-file", metavar="PATH", help="HMAC-SHA256 key (whole file) the runtime requires")
    p.add_argument("--hmac-key-env", metavar="NAME", help="environment variable holding the HMAC key")


def backend_args(p: argparse.ArgumentParser) -> None:
    """Where the jobs run (apps.backends): this machine's process pool, or a Ray cluster."""
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: a process pool here; ray: Ray jobs (the [ray] extra), a local Ray instance unless --address")
    p.add_argument("--address", metavar="HOST:PORT", help="a running Ray cluster's head (`ray start --head` prints it)")


def hmac_key(args) -> bytes | None:
    from gac_runtime.transport.gain_protocol import load_key

    return load_key(getattr(args, "hmac_key_file", None), getattr(args, "hmac_key_env", None))


def config_arg(p: argparse.ArgumentParser, name: str, what: str) -> None:
    """``--config PATH``, default the shipped file ``name`` (found wherever the package is installed)."""
    p.add_argument("--config", metavar="PATH", default=None, help=f"{what} (default: the shipped {name}; `gac config dump DIR` copies it out)")


def shipped(path: str | None, name: str) -> Path:
    from gac_runtime.common import resources

    return Path(path) if path else resources.config_path(name)


def tasks_arg(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def check_tasks(names: Sequence[str]) -> None:
    """Every task exists and loads (before any process is spawned or folder created)."""
    from gac_runtime.control.task import load_task

    for t in names:
        load_task(t)
