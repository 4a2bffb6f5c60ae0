"""A node's settings as ROS 2 parameters, declared from a section of a config file.

The YAML holds the defaults (the only ones); each scalar field of the section's schema becomes a parameter
with its type, its description (the YAML's comment on that key) and its range (the schema's `RANGES`),
settable with `--ros-args -p name:=value` or `--params-file`. At runtime a field the node can apply
(the schema's `RUNTIME`) is applied through `on_change(settings)`; any other is refused with the reason
(`ros2 param set` prints it), as is a value of the wrong type or out of range.
"""
from __future__ import annotations

import dataclasses
import re
import typing
from pathlib import Path

from roloma_planner.schema import ConfigError, load_typed

SCALARS = (bool, int, float, str)
_KEY = re.compile(r"^(\s*)([A-Za-z_]\w*):(.*?)(?:\s#\s?(.*))?$")
_COMMENT = re.compile(r"^\s+#\s?(.*)$")


def yaml_comments(path: str | Path) -> dict[str, dict[str, str]]:
    """{section: {key: the comment after `key: value` and the comment lines below it}} of a YAML file
    whose sections are top-level keys (keys two spaces in)."""
    out: dict[str, dict[str, str]] = {}
    section, last = "", None
    for line in Path(path).read_text().splitlines():
        m = _KEY.match(line)
        if m and not m.group(1):
            section, last = m.group(2), None
            out.setdefault(section, {})
        elif m and len(m.group(1)) == 2 and section:
            last = m.group(2)
            out[section][last] = (m.group(4) or "").strip()
        elif last is not None and (c := _COMMENT.match(line)) and len(line) - len(line.lstrip()) > 2:
            out[section][last] = f"{out[section][last]} {c.group(1).strip()}".strip()
        elif not line.strip().startswith("#"):
            last = None
    return out


class SettingsParameters:
    """Declare `settings` (a schema dataclass instance: a config section) as parameters of `node`.

    fields: the fields to declare (default: every scalar one); docs: {field: description};
    on_change(new settings): called after an accepted runtime change. `self.settings` holds the current
    values (the YAML's, overridden from the command line or a parameters file)."""

    def __init__(self, node, settings, where: str, docs: dict[str, str], on_change=None, fields=None):
        from rcl_interfaces.msg import ParameterDescriptor

        self.node, self.where, self.on_change = node, where, on_change
        cls = type(settings)
        hints = typing.get_type_hints(cls)
        self.names = [f.name for f in dataclasses.fields(cls) if hints[f.name] in SCALARS
                      and (fields is None or f.name in fields)]
        self.runtime = set(getattr(cls, "RUNTIME", ()))
        self.ranges = dict(getattr(cls, "RANGES", {}))
        for name in self.names:
            lo_hi = self.ranges.get(name)
            extra = [f"range [{lo_hi[0]:g}, {lo_hi[1]:g}]"] if lo_hi else []
            extra.append("changes apply at runtime" if name in self.runtime else "read at start-up only")
            node.declare_parameter(name, getattr(settings, name), ParameterDescriptor(
                description=docs.get(name, ""), additional_constraints="; ".join(extra),
                dynamic_typing=True))          # (an int for a float is fine: checked by the schema)
        values = {n: node.get_parameter(n).value for n in self.names}
        self.settings = self._checked(settings, values)
        node.add_on_set_parameters_callback(self._on_set)

    def _checked(self, settings, values: dict):
        """`settings` with `values`, type- and range-checked by the schema; ConfigError with the reason."""
        data = {**dataclasses.asdict(settings), **values}
        new = load_typed(type(settings), data, self.where)
        for name, (lo, hi) in self.ranges.items():
            v = getattr(new, name)
            if not lo <= v <= hi:
                raise ConfigError(f"{self.where}.{name}: {v} is outside [{lo:g}, {hi:g}]")
        return new

    def _on_set(self, params):
        from rcl_interfaces.msg import SetParametersResult

        ours = {p.name: p.value for p in params if p.name in self.names}
        fixed = sorted(set(ours) - self.runtime)
        if fixed:
            return SetParametersResult(successful=False, reason=f"{', '.join(fixed)}: read at start-up only "
                                                                 "(set it in the config file or with -p)")
        if not ours:
            return SetParametersResult(successful=True)
        try:
            new = self._checked(self.settings, ours)
        except ConfigError as e:
            return SetParametersResult(successful=False, reason=str(e))
        self.settings = new
        if self.on_change is not None:
            self.on_change(new)
        self.node.get_logger().info(f"parameters changed: {ours}")
        return SetParametersResult(successful=True)


def declare_section(node, settings, config_path: str | Path, section: str, on_change=None, fields=None):
    """`SettingsParameters` for `section` of the config file at `config_path` (its comments: the docs)."""
    docs = yaml_comments(config_path).get(section, {})
    return SettingsParameters(node, settings, f"{Path(config_path).name}: {section}", docs, on_change, fields)


def node_settings(node, section: str, on_change=None, fields=None):
    """A node's `config` parameter (the system config, default config/system.yaml) and its `section` as
    parameters: (the system settings, the SettingsParameters of the section)."""
    from roloma_planner.config import config_path
    from roloma_planner.ros.settings import load_system_settings

    node.declare_parameter("config", "system")
    config = str(node.get_parameter("config").value)
    cfg = load_system_settings(config)
    return cfg, declare_section(node, getattr(cfg, section), config_path(config), section, on_change, fields)
