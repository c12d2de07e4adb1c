"""The robot links by name, each registered once (LeRobot's config-choice registry): what ``link.kind``, the factory,
``gac run --link``, ``gac emulator --protocol`` and ``gac demo`` are built from.

An entry names its settings' section under ``link:`` (a field of ``runtime.config.LinkConfig``), the function that
builds its ``Robot`` (imported only when the link is chosen: a UDP link never imports MuJoCo), the emulator side that
speaks it, and what it offers (the F/T sources it can carry, a dry run). docs/adding_a_link.md walks through adding one.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Callable

from gac_runtime.common.errors import ConfigValueError


@dataclass(frozen=True)
class LinkContext:
    """What a link's builder gets: its own settings and the run's (robot, limits, period, task, F/T source)."""

    settings: Any  # the link's section of LinkConfig (e.g. GacRobotConfig)
    robot: Any  # control.schema.RobotConfig: the model and the tool
    joint_speed_scale: float
    period_s: float
    task: Any  # control.task.Task or None
    ft_source: str  # link.ft.source
    actuation: str = "velocity"  # what the run's law commands: joint velocities or torques (a link with both starts it)


@dataclass(frozen=True)
class LinkKind:
    """One robot link."""

    name: str  # link.kind, gac run --link
    summary: str  # one line, for --help
    section: str  # the LinkConfig field holding its settings
    builder: str  # "module:function" building its Robot from a LinkContext
    aliases: tuple[str, ...] = ()  # old spellings still read in users' configs and flags
    ft_sources: tuple[str, ...] = ("rdt",)  # link.ft.source values it can take ("rdt": a Net F/T box beside it)
    emulator: str | None = None  # "module:function" serving it from `gac emulator --protocol NAME`; None: in-process
    address: str = ""  # how the banner shows where it goes, formatted with its settings ("udp://{robot_host}:{robot_port}")
    addressed: bool = False  # --host / --port set its settings' robot_host / robot_port
    dry_run: bool = False  # it can stream without moving (gac run --dry-run)
    torque: bool = False  # it carries joint torques (a torque-driven arm, the GIC/CIC laws)
    demo_ft: str | None = None  # gac demo --link NAME: the F/T source the demo runs it with (None: its first)
    joints: tuple[int, ...] | None = None  # the joint counts its wire carries (None: any arm)
    fixed_port: int | None = None  # its robot listens on this port always (FCI: TCP 1337): --host only
    period_s: float | None = None  # its robot's own cycle, which the law's period must be (FCI: 1 ms); None: any

    def check_arm(self, robot) -> None:
        """ConfigValueError (key robot.model) when its wire cannot carry this arm's joints."""
        if self.joints is not None and robot.dof not in self.joints:
            able = [k.name for k in LINKS.values() if k.joints is None or robot.dof in k.joints]
            raise ConfigValueError("model", f"{robot.name} has {robot.dof} joints; link {self.name} carries "
                                            f"{' or '.join(map(str, self.joints))}; links for it: {', '.join(able)}")

    def build(self, ctx: LinkContext):
        """The link's ``Robot`` (its module imported now)."""
        return _load(self.builder)(ctx)

    def serve(self, controller, cfg, netft=None, viewer: bool = False):
        """Its emulator side: the server `gac emulator --protocol NAME` runs (module imported now)."""
        if self.emulator is None:
            raise ValueError(f"link {self.name} has no emulator side")
        return _load(self.emulator)(controller, cfg, netft, viewer)

    def where(self, settings=None) -> str:
        """Where it goes, as the banner shows it."""
        if not self.address:
            return self.name
        return self.address.format(**(vars(settings) if settings is not None else {}))


LINKS: dict[str, LinkKind] = {}
_ALIASES: dict[str, str] = {}


def register(kind: LinkKind) -> LinkKind:
    """Add a link (at import of this module, below; a plug-in may call it before the config is loaded)."""
    for n in (kind.name, *kind.aliases):
        if n in LINKS or n in _ALIASES:
            raise ValueError(f"link {n!r} is registered twice")
    LINKS[kind.name] = kind
    _ALIASES.update({a: kind.name for a in kind.aliases})
    return kind


def get_link(name: str) -> LinkKind:
    """The link of that name or alias; ConfigValueError naming the known ones."""
    kind = LINKS.get(_ALIASES.get(name, name))
    if kind is None:
        raise ConfigValueError("kind", f"expected one of {', '.join(repr(n) for n in choices())}, got {name!r}")
    return kind


def choices(with_aliases: bool = True) -> list[str]:
    """Every link name (and alias), for a flag's choices."""
    return [*LINKS, *(_ALIASES if with_aliases else ())]


def emulated(with_aliases: bool = False) -> list[str]:
    """The links `gac emulator` can speak (with their aliases: its --protocol choices)."""
    names = [k.name for k in LINKS.values() if k.emulator]
    return names + ([a for a, n in _ALIASES.items() if n in names] if with_aliases else [])


def _load(path: str) -> Callable:
    module, _, attr = path.partition(":")
    return getattr(importlib.import_module(module), attr)


register(LinkKind(
    "gac", "the project's protocol over UDP (its emulator, or a relay to a controller)", "gac",
    "gac_runtime.robots.gac.robot:build", aliases=("udp",), ft_sources=("robot", "rdt"),
    emulator="gac_runtime.emulator.server:serve_gac", address="udp://{robot_host}:{robot_port}", addressed=True,
    torque=True, joints=(6,)))
register(LinkKind(
    "stream-motion", "a FANUC controller's Stream Motion (J519)", "stream_motion",
    "gac_runtime.robots.stream_motion.robot:build", ft_sources=("status", "rdt"),
    emulator="gac_runtime.emulator.stream_motion_server:serve_stream_motion",
    address="stream-motion://{robot_host}:{robot_port}", addressed=True, dry_run=True, demo_ft="rdt", joints=(6,)))
register(LinkKind(
    "franka", "a Franka FR3 over FCI, through Franka's own library (pylibfranka, the 'franka' extra)", "franka",
    "gac_runtime.robots.franka.robot:build", aliases=("fci",), ft_sources=("robot", "rdt"),
    emulator="gac_runtime.emulator.fci_server:serve_fci", address="fci://{robot_host}", addressed=True,
    torque=True, joints=(7,), demo_ft="robot", fixed_port=1337, period_s=0.001, dry_run=True))
register(LinkKind(
    "ur", "a Universal Robots e-Series arm over RTDE, through ur_rtde (the 'ur' extra)", "ur",
    "gac_runtime.robots.ur.robot:build", aliases=("rtde",), ft_sources=("robot", "rdt"),
    emulator="gac_runtime.emulator.ur_server:serve_ur", address="rtde://{robot_host}", addressed=True,
    joints=(6,), demo_ft="robot", fixed_port=30004, period_s=0.002, dry_run=True))
register(LinkKind(
    "sim", "the emulated robot in this process (MuJoCo)", "sim", "gac_runtime.robots.sim.robot:build",
    ft_sources=("robot", "rdt"), address="in-process robot", torque=True))
