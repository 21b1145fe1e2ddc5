"""Node profiles: which fields of a node config a ROS user sets as parameters, and a YAML profile for the rest.

A node config dataclass names its user-facing fields (topics, frames, rates, threads, output paths) in a
``USER_PARAMETERS: ClassVar[UserParameters]`` and has a ``profile: str`` field. Its effective config is the
dataclass defaults, then the profile's values, then the ROS parameters the user set. A profile is a YAML
mapping of flat dotted names of the node config (``tracking.min_score``); names of the node's algorithm
section may drop the section (``max_side`` for ``matching.max_side``), so the profiles of the offline CLIs
serve the node unchanged. A profile may set a user-facing field too: it is then that parameter's default.

ROS-free: seafuse_ros.params declares the parameters; tests and tools call `node_config`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from seafuse_common.config import ConfigError, coerce_flat, flatten, from_flat, leaf_types
from seafuse_common.paths import config_file

PROFILE = "profile"
"""The ROS parameter (and node config field) naming the profile."""


def read_profile(name: str, folder: Path, what: str) -> dict[str, Any]:
    """{dotted name: value} of a profile: '' -> {}; a .yaml/.yml path (or such a file in ros_ws/config); else
    `folder`/NAME.yaml. Keys are not checked here (`UserParameters.profile_values` does).

    Raises:
        ConfigError: unknown profile, unreadable file, or not a flat mapping.
    """
    if not name:
        return {}
    path = config_file(name) if name.endswith((".yaml", ".yml")) else folder / f"{name}.yaml"
    try:
        values = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        known = ", ".join(sorted(p.stem for p in folder.glob("*.yaml")))
        raise ConfigError(f"{what} {name!r} ({path}): {exc} (shipped: {known or 'none'})") from None
    if not isinstance(values, dict) or any(isinstance(v, dict) for v in values.values()):
        raise ConfigError(f"{what} {path}: expected a mapping of flat dotted names")
    return values


def yaml_profiles(folder: Path, what: str) -> Callable[[str], dict[str, Any]]:
    """A profile loader for `UserParameters.load`: `read_profile` over `folder`."""
    return lambda name: read_profile(name, folder, what)


@dataclass(frozen=True)
class UserParameters:
    """The ROS parameters of a node (its user-facing fields and `profile`); a profile sets the other fields."""

    names: tuple[str, ...]
    """Dotted names of the node config declared as ROS parameters, besides `profile`."""
    load: Callable[[str], dict[str, Any]]
    """Profile name or YAML path -> its {dotted name: value}; '' -> {}."""
    section: str = ""
    """The node config's algorithm section (e.g. 'matching'): a profile key that names no node config field is
    read under it; empty = none."""

    def declared(self) -> tuple[str, ...]:
        """Every ROS parameter of the node config: `profile`, then `names`."""
        return (PROFILE, *self.names)

    def check(self, config_cls: type) -> None:
        """Raises TypeError when a name is not a leaf field of config_cls or it has no `profile` field."""
        missing = [n for n in self.declared() if n not in leaf_types(config_cls)]
        if missing:
            raise TypeError(f"{config_cls.__name__}.USER_PARAMETERS: no such field(s): {', '.join(missing)}")

    def profile_values(self, config_cls: type, name: str) -> dict[str, Any]:
        """The profile's values under node config names, type-checked (not validated).

        Raises:
            ConfigError: unknown profile, a key naming no field (or `profile`), a value of the wrong type.
        """
        known = leaf_types(config_cls)
        values, unknown = {}, []
        for key, value in self.load(name).items():
            target = self._field(str(key), known)
            if target in (None, PROFILE):
                unknown.append(str(key))
            else:
                values[target] = value
        if unknown:
            where = f"{config_cls.__name__}" + (f" or of its {self.section!r} section" if self.section else "")
            raise ConfigError(
                f"profile {name!r}: unknown key(s) {', '.join(sorted(unknown))} (expected flat dotted field names of "
                f"{where}, docs/parameters.md)"
            )
        try:
            return coerce_flat(config_cls, values)
        except ConfigError as exc:
            raise ConfigError(f"profile {name!r}: {exc}") from None

    def _field(self, key: str, known: dict[str, Any]) -> str | None:
        in_section = f"{self.section}.{key}" if self.section else ""
        if key in known and in_section in known:
            raise ConfigError(f"profile key {key!r} is ambiguous: {key} or {in_section}")
        return key if key in known else in_section if in_section in known else None

    def defaults(self, config_cls: type, profile: str) -> dict[str, Any]:
        """{dotted name: value} of the dataclass defaults with the profile's values over them."""
        return {**flatten(config_cls()), **self.profile_values(config_cls, profile), PROFILE: profile}

    def build(self, config_cls: type, parameters: dict[str, Any]) -> Any:
        """The validated config of these ROS parameter values (those the user set; the rest keep the profile's).

        Raises:
            ConfigError: a parameter the node does not declare, a bad profile, or an invalid value.
        """
        refused = sorted(set(parameters) - set(self.declared()))
        if refused:
            raise ConfigError(not_declared_message(config_cls, refused))
        return from_flat(config_cls, {**self.defaults(config_cls, parameters.get(PROFILE, "")), **parameters})


def not_declared_message(config_cls: type, names: list[str]) -> str:
    """Why parameters are refused: each is a profile field or unknown."""
    known = leaf_types(config_cls)
    kinds = [f"{n} ({'a profile field' if n in known else 'unknown'})" for n in names]
    return (
        f"not ROS parameters of this node: {', '.join(kinds)}; algorithm fields are set in a profile YAML "
        "(profile:=FILE.yaml or a shipped name, docs/parameters.md)"
    )


def node_config(config_cls: type, parameters: dict[str, Any] | None = None) -> Any:
    """The config a node with `config_cls` runs under these ROS parameter values (`UserParameters.build`)."""
    return config_cls.USER_PARAMETERS.build(config_cls, parameters or {})
