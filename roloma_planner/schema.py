"""Typed configuration: one dataclass schema per YAML file, loaded with validation.

The YAML files under `config/` hold the only defaults: a schema's fields have no default values, so a
missing key is an error, and so is an unknown one (a typo must not be silently ignored). Types are
checked and converted (an int is accepted for a float). A field may default to None only when its key is
optional (absent = not used, e.g. a gain group's `joints`); a class attribute `RETIRED = {key: why}`
refuses keys that were removed, with the reason. Nested dataclasses, `list[T]`, `tuple[T, ...]`,
`dict[str, T]`, `T | None` and `typing.Any` (taken as is) are supported.

    @dataclass(frozen=True)
    class Gait:
        period: float          # [s]
    settings = load_typed(Gait, {"period": 0.5}, "config/controller.yaml: gait")
"""
from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any


class ConfigError(ValueError):
    """A configuration file does not match its schema; the message names the file and the key."""


def load_typed(cls, data: Any, where: str):
    """`data` (a dict from YAML) as an instance of the dataclass `cls`; `where` names it in errors."""
    return _convert(cls, data, where)


def _convert(tp, value: Any, where: str):
    if tp is Any:
        return value
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in (a for a in args if a is not type(None)):
            try:
                return _convert(arg, value, where)
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError(errors[0] if len(errors) == 1 else f"{where}: {value!r} matches none of {tp}")
    if dataclasses.is_dataclass(tp):
        return _dataclass(tp, value, where)
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        args = typing.get_args(tp)
        item = args[0] if args else Any
        out = [_convert(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping, got {value!r}")
        _, item = typing.get_args(tp) or (str, Any)
        return {str(k): _convert(item, v, f"{where}.{k}") for k, v in value.items()}
    return _scalar(tp, value, where)


def _scalar(tp, value: Any, where: str):
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if tp is int and float(value) != int(value):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return tp(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    raise TypeError(f"schema type {tp!r} at {where} is not supported")


def _dataclass(cls, value: Any, where: str):
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: expected a mapping with keys {', '.join(_names(cls))}, got {value!r}")
    hints = typing.get_type_hints(cls)
    names = _names(cls)
    retired = getattr(cls, "RETIRED", {})
    gone = [k for k in value if k in retired]
    if gone:
        raise ConfigError(f"{where}: '{gone[0]}' is gone: {retired[gone[0]]}")
    unknown = [k for k in value if k not in names]
    if unknown:
        raise ConfigError(f"{where}: unknown key '{unknown[0]}' (expected one of {', '.join(names)})")
    optional = {f.name for f in dataclasses.fields(cls) if f.default is None}
    missing = [n for n in names if n not in value and n not in optional]
    if missing:
        raise ConfigError(f"{where}: missing key '{missing[0]}'")
    kwargs = {n: _convert(hints[n], value[n], f"{where}.{n}" if where else n) for n in names if n in value}
    obj = cls(**kwargs)
    check = getattr(obj, "check", None)
    if check is not None:
        reason = check()
        if reason:
            raise ConfigError(f"{where}: {reason}")
    return obj


def _names(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls) if f.init]


class ConfigFile:
    """Base of the schema of one file under config/ (`FILE`, without .yaml): `Schema.load()` reads it."""

    FILE = ""

    @classmethod
    def load(cls, config: str | dict | None = None):
        """config/<FILE>.yaml, another name or path, or an already loaded dict, checked against the schema."""
        return load_settings(cls, cls.FILE if config is None else config)


def load_settings(cls, config: str | dict):
    """`config/<name>.yaml` (a name or a path), or an already loaded dict, as the schema `cls`."""
    from roloma_planner.config import config_dir, load_config

    if isinstance(config, dict):
        return load_typed(cls, config, "config")
    where = config if config.endswith(".yaml") else str(config_dir() / f"{config}.yaml")
    return load_typed(cls, load_config(config), where)
