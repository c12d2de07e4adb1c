"""Logging through structlog: readable console lines on stderr, and JSON lines to a file when asked.

Library code gets a logger with ``get_logger(__name__)`` and logs one event per thing that happened,
with fields: ``log.info("episode_done", success=True, ticks=812)``.
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path
from typing import IO

import structlog

_LEVELS = {"debug": logging.DEBUG, "info": logging.INFO, "warning": logging.WARNING, "error": logging.ERROR}
_json_file: IO[str] | None = None


class _JsonLinesTee:
    """Processor that writes each event as one JSON line to a file, then passes it on unchanged."""

    def __init__(self, stream: IO[str]):
        self.stream = stream

    def __call__(self, logger, method_name, event_dict):
        self.stream.write(json.dumps(event_dict, default=str) + "\n")
        self.stream.flush()
        return event_dict


def configure(level: str = "info", json_path: str | Path | None = None, console: bool = True) -> None:
    """Set up logging for a process: console renderer on stderr, optional JSON lines file."""
    global _json_file
    if level not in _LEVELS:
        raise ValueError(f"log level: expected one of {sorted(_LEVELS)}, got {level!r}")
    processors: list = [
        structlog.contextvars.merge_contextvars,
        structlog.processors.add_log_level,
        structlog.processors.TimeStamper(fmt="iso", utc=True),
        structlog.processors.format_exc_info,
    ]
    if _json_file is not None:
        _json_file.close()
        _json_file = None
    if json_path is not None:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        _json_file = open(json_path, "a", encoding="utf-8")
        processors.append(_JsonLinesTee(_json_file))
    if console:
        processors.append(structlog.dev.ConsoleRenderer(colors=sys.stderr.isatty()))
    else:
        processors.append(_drop)
    structlog.configure(
        processors=processors,
        wrapper_class=structlog.make_filtering_bound_logger(_LEVELS[level]),
        logger_factory=structlog.PrintLoggerFactory(file=sys.stderr) if console else structlog.ReturnLoggerFactory(),
        cache_logger_on_first_use=False,
    )


def _drop(logger, method_name, event_dict):
    return ""


def get_logger(name: str | None = None):
    return structlog.get_logger(name) if name else structlog.get_logger()


if not structlog.is_configured():  # used as a library (a script, a notebook): warnings and errors on stderr only;
    configure("warning")            # the CLI, or the user's own structlog set-up, decides otherwise
