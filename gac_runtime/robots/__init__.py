"""Robot models and (from the runtime issue on) the pluggable robot interface."""

from gac_runtime.robots.description import RobotDescription
from gac_runtime.robots.lrmate200id7l import LRMATE200ID7L

_REGISTRY = {LRMATE200ID7L.name: LRMATE200ID7L}


def get_robot(name: str) -> RobotDescription:
    """Look a built-in robot description up by name."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown robot model {name!r}; known: {sorted(_REGISTRY)}") from None


__all__ = ["RobotDescription", "LRMATE200ID7L", "get_robot"]
