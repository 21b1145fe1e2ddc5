"""Typed configuration dataclasses: flattening to dotted names, field docs, validation.

Every algorithm has one config dataclass whose fields carry a docstring (the string literal right
after the field, as in nerfstudio). Nested dataclasses become dotted names
(``registration.max_correspondence_distance``); the same names are used for ROS parameters and
for YAML files, so a value means the same thing everywhere.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import textwrap
import typing
from typing import Any


class ConfigError(ValueError):
    """A configuration value is missing, of the wrong type, or out of range."""


@functools.cache
def field_docs(cls: type) -> dict[str, str]:
    """Return {field name: docstring} for a dataclass, read from its source (empty if unavailable)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for stmt, nxt in zip(body, [*body[1:], None]):
            if (
                isinstance(stmt, ast.AnnAssign)
                and isinstance(stmt.target, ast.Name)
                and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant)
                and isinstance(nxt.value.value, str)
            ):
                docs[stmt.target.id] = " ".join(nxt.value.value.split())
    return docs


def _resolved_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def leaf_types(config_cls: type, prefix: str = "") -> dict[str, Any]:
    """Return {dotted name: annotated type} for every leaf field of a config dataclass."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config_cls):
        ftype = _resolved_types(config_cls)[f.name]
        if dataclasses.is_dataclass(ftype):
            out.update(leaf_types(ftype, prefix + f.name + "."))
        else:
            out[prefix + f.name] = ftype
    return out


def flatten(config: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten a (nested) dataclass instance into {dotted name: value}; tuples become lists."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        name = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            out.update(flatten(value, prefix=name + "."))
        else:
            out[name] = list(value) if isinstance(value, tuple) else value
    return out


def describe(config_cls: type, prefix: str = "") -> dict[str, str]:
    """Return {dotted name: docstring} for every leaf field of a config dataclass."""
    out: dict[str, str] = {}
    types = _resolved_types(config_cls)
    docs = field_docs(config_cls)
    for f in dataclasses.fields(config_cls):
        name = f"{prefix}{f.name}"
        ftype = types[f.name]
        if dataclasses.is_dataclass(ftype):
            out.update(describe(ftype, prefix=name + "."))
        else:
            out[name] = docs.get(f.name, "")
    return out


def _coerce(name: str, value: Any, ftype: Any) -> Any:
    origin = typing.get_origin(ftype)
    if ftype is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{name}: expected a bool, got {value!r}")
        return value
    if ftype is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{name}: expected an integer, got {value!r}")
        return value
    if ftype is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{name}: expected a number, got {value!r}")
        return float(value)
    if ftype is str:
        if not isinstance(value, str):
            raise ConfigError(f"{name}: expected a string, got {value!r}")
        return value
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{name}: expected a list, got {value!r}")
        args = typing.get_args(ftype)
        item_type = args[0] if args else Any
        items = [_coerce(f"{name}[{i}]", v, item_type) if item_type is not Any else v for i, v in enumerate(value)]
        if origin is tuple and len(args) > 1 and args[1] is not Ellipsis and len(items) != len(args):
            raise ConfigError(f"{name}: expected {len(args)} values, got {len(items)}")
        return tuple(items) if origin is tuple else items
    if origin is typing.Literal:
        if value not in typing.get_args(ftype):
            raise ConfigError(f"{name}: expected one of {typing.get_args(ftype)}, got {value!r}")
        return value
    return value


def coerce_flat(config_cls: type, values: dict[str, Any]) -> dict[str, Any]:
    """{dotted name: value} type-checked against the leaf fields of config_cls (tuples as lists), not validated.

    Raises ConfigError for an unknown name or a value of the wrong type.
    """
    types = leaf_types(config_cls)
    unknown = sorted(k for k in values if k not in types)
    if unknown:
        raise ConfigError(f"unknown parameter(s) for {config_cls.__name__}: {', '.join(unknown)}")
    out = {}
    for name, value in values.items():
        value = _coerce(name, value, types[name])
        out[name] = list(value) if isinstance(value, tuple) else value
    return out


def from_flat(config_cls: type, values: dict[str, Any], prefix: str = "") -> Any:
    """Build a config from {dotted name: value}; missing names keep defaults, unknown ones fail."""
    known = set(describe(config_cls, prefix))
    unknown = sorted(k for k in values if k.startswith(prefix) and k not in known)
    if unknown and not prefix:
        raise ConfigError(f"unknown parameter(s) for {config_cls.__name__}: {', '.join(unknown)}")
    types = _resolved_types(config_cls)
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(config_cls):
        name = f"{prefix}{f.name}"
        ftype = types[f.name]
        if dataclasses.is_dataclass(ftype):
            kwargs[f.name] = from_flat(ftype, values, prefix=name + ".")
        elif name in values:
            kwargs[f.name] = _coerce(name, values[name], ftype)
    config = config_cls(**kwargs)
    if not prefix:
        validate(config)
    return config


def validate(config: Any) -> None:
    """Call ``validate()`` on the config and every nested config that defines it."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            validate(value)
    check = getattr(config, "validate", None)
    if callable(check):
        check()


def require(condition: bool, message: str) -> None:
    """Raise ConfigError(message) unless condition holds; used inside ``validate()`` methods."""
    if not condition:
        raise ConfigError(message)


def format_config(config: Any) -> str:
    """One ``name: value`` line per leaf field, for logging the effective configuration."""
    return "\n".join(f"  {k}: {v!r}" for k, v in flatten(config).items())
