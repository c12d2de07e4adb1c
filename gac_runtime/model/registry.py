"""The built-in robot descriptions by name."""

from __future__ import annotations

from gac_runtime.common.errors import ModelError
from gac_runtime.model.description import RobotDescription
from gac_runtime.model.fr3 import FR3
from gac_runtime.model.lrmate200id7l import LRMATE200ID7L
from gac_runtime.model.ur5e import UR5E

ROBOTS: dict[str, RobotDescription] = {r.name: r for r in (LRMATE200ID7L, FR3, UR5E)}


def get_robot(name: str) -> RobotDescription:
    """Look a built-in robot description up by name."""
    try:
        return ROBOTS[name]
    except KeyError:
        raise ModelError(f"unknown robot model {name!r}; known: {', '.join(sorted(ROBOTS))}") from None
