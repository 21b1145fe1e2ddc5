"""Dotted-name overrides of (nested) config dataclasses: 'camera.width=640', 'boats=8'."""

from __future__ import annotations

import dataclasses
from typing import Any

import yaml

from seafuse_common.config import ConfigError


def set_dotted(config: Any, name: str, value: Any) -> Any:
    """Copy of config with the (dotted) field `name` replaced by value."""
    head, _, rest = name.partition(".")
    if not dataclasses.is_dataclass(config) or head not in {f.name for f in dataclasses.fields(config)}:
        raise ConfigError(f"unknown config field {name!r} for {type(config).__name__}")
    if rest:
        return dataclasses.replace(config, **{head: set_dotted(getattr(config, head), rest, value)})
    current = getattr(config, head)
    if isinstance(current, tuple) and isinstance(value, list):
        value = tuple(value)
    elif isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    return dataclasses.replace(config, **{head: value})


def apply_overrides(config: Any, assignments: list[str]) -> Any:
    """Apply 'name=value' strings (values parsed as YAML: 640, 0.5, [1, 2], null, anchor)."""
    for text in assignments:
        name, sep, raw = text.partition("=")
        if not sep:
            raise ConfigError(f"override {text!r} is not of the form name=value")
        config = set_dotted(config, name.strip(), yaml.safe_load(raw))
    config.validate()
    return config
