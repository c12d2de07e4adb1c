"""One registry of links (robots/registry.py): link.kind, the factory, `gac run --link`, `gac emulator --protocol`
and `gac demo --link` are built from it; a link registered there is buildable; old spellings still read."""

import dataclasses
import typing

import pytest

from gac_runtime.cli import build_parser
from gac_runtime.common.config import ConfigError, from_dict
from gac_runtime.emulator.server import EmulatorProcessConfig
from gac_runtime.robots import registry as R
from gac_runtime.robots.base import Robot
from gac_runtime.runtime.config import LinkConfig, load_run_config


def _choices(command: str, flag: str) -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, type(parser._subparsers._group_actions[0])))
    action = next(a for a in sub.choices[command]._actions if flag in a.option_strings)
    return list(action.choices)


def test_every_link_has_its_section_and_every_command_its_choices():
    fields = {f.name: f for f in dataclasses.fields(LinkConfig)}
    for kind in R.LINKS.values():
        assert kind.section in fields, f"LinkConfig has no section {kind.section!r} for link {kind.name}"
    assert _choices("run", "--link") == R.choices()
    assert _choices("emulator", "--protocol") == R.emulated(with_aliases=True)
    assert _choices("demo", "--link") == R.emulated()
    protocol = typing.get_type_hints(EmulatorProcessConfig)["protocol"]
    assert set(typing.get_args(protocol)) == set(R.emulated(with_aliases=True))  # the emulator's own config speaks the same names


def test_an_unknown_link_names_the_known_ones():
    with pytest.raises(ConfigError, match=r"link.kind: expected one of 'gac', 'stream-motion', 'franka', 'ur', 'sim', 'udp', 'fci', 'rtde', got 'fr3'"):
        load_run_config(overrides={"link.kind": "fr3"})
    with pytest.raises(ConfigError, match="link stream-motion takes 'status', 'rdt'"):
        load_run_config(overrides={"link.kind": "stream-motion", "link.ft.source": "robot"})


def test_the_old_spellings_still_read():
    cfg = load_run_config(overrides={"link.kind": "udp", "link.udp.robot_port": 61001})
    assert cfg.link.kind == "gac" and cfg.link.gac.robot_port == 61001  # the shipped file's gac: section, merged
    assert cfg.link.gac.robot_host == "127.0.0.1"
    old = from_dict(LinkConfig, {"kind": "udp", "udp": {"robot_port": 61002}})
    assert old.kind == "gac" and old.gac.robot_port == 61002


class Double(Robot):
    def __init__(self, ctx):
        super().__init__(qdot_max=[1.0] * 6)
        self.ctx = ctx

    def connect(self, timeout_s=2.0):
        raise NotImplementedError

    def _read_state(self, timeout_s=0.0, due_ns=None, spin_s=0.0003):
        raise NotImplementedError

    def _send(self, seq, qdot, last):
        raise NotImplementedError

    def _finish(self):
        pass

    def disconnect(self):
        pass

    @property
    def is_connected(self):
        return False


def build_double(ctx):
    return Double(ctx)


def test_a_registered_link_is_built_by_the_factory_with_its_own_settings():
    from gac_runtime.runtime import make_robot

    R.register(R.LinkKind("double", "a test double", "sim", "test_registry:build_double", ft_sources=("robot",)))
    try:
        cfg = load_run_config(overrides={"link.kind": "double", "link.sim.seed": 7, "gain_channel.enabled": False})
        r = make_robot(cfg, None)
        assert isinstance(r, Double) and r.ctx.settings.seed == 7 and r.ctx.period_s == cfg.controller.period_s
        with pytest.raises(ValueError, match="registered twice"):
            R.register(R.LinkKind("double", "again", "sim", "test_registry:build_double"))
    finally:
        R.LINKS.pop("double")
