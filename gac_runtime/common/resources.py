"""The shipped configs and tasks, found with importlib.resources wherever the package is installed.

Their source is the repository's top-level ``configs/``; the build maps it into the package as
``gac_runtime.configs`` (pyproject.toml), so an editable install reads the clone's files and a wheel its own copy.
"""

from __future__ import annotations

import shutil
from importlib import resources
from pathlib import Path

from gac_runtime.common.errors import GacError


class UnknownTaskError(GacError):
    """A task name that is neither a shipped task nor a file."""


def config_dir() -> Path:
    """The folder of the shipped configs (runtime.yaml, emulator.yaml, ... and tasks/)."""
    return Path(str(resources.files("gac_runtime.configs")))


def config_path(name: str) -> Path:
    """A shipped config file by name, e.g. ``config_path("runtime.yaml")``."""
    return config_dir() / name


def shipped_tasks() -> list[str]:
    return sorted(f.stem for f in (config_dir() / "tasks").glob("*.yaml"))


def task_path(name_or_path: str | Path) -> Path:
    """A task file by shipped name (``default``) or by path; an unknown name lists the known ones."""
    p = Path(name_or_path)
    if p.suffix or p.exists():
        return p
    candidate = config_dir() / "tasks" / f"{name_or_path}.yaml"
    if candidate.exists():
        return candidate
    raise UnknownTaskError(f"unknown task {str(name_or_path)!r}: expected a path to a task YAML or one of "
                           f"{', '.join(shipped_tasks())}")


def dump(dest: str | Path) -> list[Path]:
    """Copy the shipped configs and tasks into ``dest`` for a user to edit; existing files are kept."""
    dest = Path(dest)
    src = config_dir()
    written = []
    for f in sorted(src.rglob("*.yaml")):
        target = dest / f.relative_to(src)
        if target.exists():
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(f, target)
        written.append(target)
    return written
