"""YAML configuration loaded into typed, frozen dataclasses.

``load(path, Schema)`` reads a YAML mapping and builds ``Schema`` from it, field by field, by the
dataclass type hints. Every problem is a ``ConfigError`` naming the file, the key path (``a.b[2]``) and
what was expected: an unknown key, a missing key, a wrong type, or a value a section's own check refused.
A field with a default may be left out; every other field must be present.
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

import numpy as np
import yaml

from gac_runtime.common.errors import ConfigError, ConfigValueError, GacError

T = TypeVar("T")


def _join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def _type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if origin in (Union, types.UnionType):
        return " or ".join(_type_name(a) for a in get_args(tp))
    if origin is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_plural(args[0])}"
        return f"a list of {len(args)} {_plural(args[0]) if len(set(args)) == 1 else 'values'}"
    if origin in (list,):
        return f"a list of {_plural(get_args(tp)[0])}"
    if origin in (dict,):
        return f"a mapping of {_type_name(get_args(tp)[1])}"
    if dataclasses.is_dataclass(tp):
        return f"a mapping ({tp.__name__})"
    if tp is type(None):
        return "null"
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string", Path: "a path"}.get(
        tp, getattr(tp, "__name__", str(tp))
    )


def _plural(tp: Any) -> str:
    return {float: "numbers", int: "integers", str: "strings", bool: "booleans"}.get(tp, f"items ({_type_name(tp)})")


def _got(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"boolean {value}"
    if isinstance(value, (int, float)):
        return f"number {value}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "a mapping"
    return type(value).__name__


# a number with an exponent but no dot (1e5, -2E-3) or no sign after it (1.0e308): YAML 1.2 reads a float, PyYAML
# (YAML 1.1) a string
_YAML11_MISSED_FLOAT = re.compile(r"[-+]?([0-9]+(\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+")


def _convert(tp: Any, value: Any, file: str, path: str) -> Any:
    origin = get_origin(tp)

    def fail() -> typing.NoReturn:
        raise ConfigError(file, path, f"expected {_type_name(tp)}, got {_got(value)}")

    if tp is Any:
        return value
    if origin in (Union, types.UnionType):
        args = get_args(tp)
        if value is None:
            if type(None) in args:
                return None
            fail()
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(arg, value, file, path)
            except ConfigError as e:
                errors.append(e)
        if len(errors) == 1:
            raise errors[0]
        fail()
    if origin is Literal:
        if value in get_args(tp) and not isinstance(value, bool):
            return value
        fail()
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            fail()
        return _build(tp, value, file, path)
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, list):
            fail()
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, file, _join(path, i)) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(file, path, f"expected {_type_name(tp)}, got a list of {len(value)}")
        return tuple(_convert(a, v, file, _join(path, i)) for i, (a, v) in enumerate(zip(args, value)))
    if origin is list:
        if not isinstance(value, list):
            fail()
        return [_convert(get_args(tp)[0], v, file, _join(path, i)) for i, v in enumerate(value)]
    if origin is dict:
        kt, vt = get_args(tp)
        if not isinstance(value, dict):
            fail()
        return {_convert(kt, k, file, _join(path, str(k))): _convert(vt, v, file, _join(path, str(k))) for k, v in value.items()}
    if tp is bool:
        if isinstance(value, bool):
            return value
        fail()
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        fail()
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str) and _YAML11_MISSED_FLOAT.fullmatch(value):  # 1e5: a number in YAML 1.2, PyYAML's string
            return float(value)
        fail()
    if tp is str:
        if isinstance(value, str):
            return value
        fail()
    if tp is Path:
        if isinstance(value, str):
            return Path(value)
        fail()
    raise TypeError(f"config schema uses an unsupported type {tp!r} at {path}")  # a bug in the schema


def _build(cls: type[T], data: dict, file: str, path: str) -> T:
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for old, new in getattr(cls, "KEY_ALIASES", {}).items():  # a key's old name, still read
        if old in data:
            value = data[old]
            if new in data:  # both (a file's new section, an old flag's key): merged, the later key winning
                if not (isinstance(data[new], dict) and isinstance(value, dict)):
                    raise ConfigError(file, _join(path, old), f"both {old!r} and {new!r}: {old!r} is the old name of "
                                                              f"{new!r}, keep one")
                value = {**data[new], **value}
            data = {**{k: v for k, v in data.items() if k != old}, new: value}
    for key in data:
        if key not in fields:
            raise ConfigError(file, _join(path, str(key)), f"unknown key; {cls.__name__} takes: {', '.join(fields)}")
    kwargs = {}
    for name, f in fields.items():
        sub = _join(path, name)
        if name in data:
            kwargs[name] = _convert(hints[name], data[name], file, sub)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(file, sub, f"missing key (expected {_type_name(hints[name])})")
    try:
        return cls(**kwargs)
    except ConfigValueError as e:
        raise ConfigError(file, _join(path, e.field) if e.field else path, e.message) from None
    except GacError as e:
        raise ConfigError(file, path, str(e)) from None


def from_dict(cls: type[T], data: Any, *, file: str | Path = "<dict>") -> T:
    """Build the dataclass ``cls`` from a plain mapping (what ``load`` does after parsing YAML)."""
    if not isinstance(data, dict):
        raise ConfigError(file, "", f"expected a mapping ({cls.__name__}), got {_got(data)}")
    return _build(cls, data, str(file), "")


def load_yaml(path: str | Path) -> Any:
    """Parse a YAML file; unreadable files and syntax errors become ConfigError."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ConfigError(path, "", f"cannot read: {e.strerror}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ConfigError(path, "", f"invalid YAML: {where}{getattr(e, 'problem', e)}") from None


def load(path: str | Path, cls: type[T]) -> T:
    """Load the YAML file at ``path`` into the dataclass ``cls``."""
    return from_dict(cls, load_yaml(path), file=path)


def to_dict(obj: Any) -> Any:
    """A config dataclass back to plain YAML-able data."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
    if isinstance(obj, (tuple, list)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    if isinstance(obj, Path):
        return str(obj)
    return obj


def positive(name: str, values) -> None:
    """Refuse (ConfigValueError) anything but finite numbers > 0."""
    a = np.atleast_1d(np.asarray(values, dtype=float))
    if not np.all(np.isfinite(a)) or np.any(a <= 0.0):
        raise ConfigValueError(name, f"every value must be a finite number > 0, got {np.asarray(values).tolist()}")


# ----------------------------------------------------------------------------- overrides (flags, --set)


@dataclasses.dataclass(frozen=True)
class Override:
    """One value put into a config before it is checked: ``key`` a dotted path, ``source`` what set it (a flag)."""

    key: str
    value: Any
    source: str


def parse_set(text: str) -> Override:
    """``--set a.b=VALUE``: VALUE is read as YAML (``0.004``, ``true``, ``[1, 2, 3]``, ``null``, ``gac``)."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise ConfigError("--set", text, "expected KEY.PATH=VALUE, e.g. --set loop.pacing=robot")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    if isinstance(value, str):  # YAML 1.1 reads 1e-5 (no dot) as a string; on a command line it is a number
        try:
            value = float(value) if value.strip().lower() not in ("nan", "inf", "-inf", "+inf", "infinity") else value
        except ValueError:
            pass
    return Override(key, value, f"--set {key}")


def apply_overrides(data: Any, overrides: typing.Sequence[Override]) -> Any:
    """A copy of the parsed YAML ``data`` with each override's value put at its dotted key."""
    import copy

    data = copy.deepcopy(data) if data is not None else {}
    for o in overrides:
        node = data
        parts = o.key.split(".")
        for part in parts[:-1]:
            if not isinstance(node, dict):
                raise ConfigError(o.source, o.key, f"{part!r} is not a section")
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        if not isinstance(node, dict):
            raise ConfigError(o.source, o.key, "is not inside a section")
        node[parts[-1]] = o.value
    return data


def _blame(e: ConfigError, overrides: typing.Sequence[Override]) -> ConfigError:
    """The same error, attributed to the flag that set the key (the last one wins, as in the config)."""
    for o in reversed(overrides):
        if e.key == o.key or e.key.startswith(o.key + ".") or e.key.startswith(o.key + "[") or o.key.startswith(e.key + "."):
            return ConfigError(o.source, e.key, e.message)
    return e


def load_with(path: str | Path, cls: type[T], overrides: typing.Sequence[Override] = ()) -> T:
    """``load`` with overrides put in before the schema checks: a flag is checked exactly as the file would be."""
    data = apply_overrides(load_yaml(path), overrides)
    try:
        return from_dict(cls, data, file=path)
    except ConfigError as e:
        raise _blame(e, overrides) from None
