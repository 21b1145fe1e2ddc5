"""Declare ROS parameters from a config dataclass and read the validated config back."""

from __future__ import annotations

import dataclasses
import typing

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.parameter import Parameter

from seafuse_bags.config import ConfigError, describe, flatten, from_flat

# An empty list default carries no type: declare such parameters with an explicit array type.
_LIST_TYPES = {
    float: Parameter.Type.DOUBLE_ARRAY,
    int: Parameter.Type.INTEGER_ARRAY,
    str: Parameter.Type.STRING_ARRAY,
    bool: Parameter.Type.BOOL_ARRAY,
}


def _leaf_types(config_cls: type, prefix: str = "") -> dict[str, typing.Any]:
    out = {}
    hints = typing.get_type_hints(config_cls)
    for f in dataclasses.fields(config_cls):
        ftype = hints[f.name]
        if dataclasses.is_dataclass(ftype):
            out.update(_leaf_types(ftype, prefix + f.name + "."))
        else:
            out[prefix + f.name] = ftype
    return out


def declare_config(node, config_cls: type, *, prefix: str = ""):
    """Declare one parameter per leaf field of config_cls (dotted names, docstrings as
    descriptions, defaults from the dataclass), then build and validate the config.

    Raises ConfigError naming the parameter when an override has the wrong type or a value is
    out of range.
    """
    defaults = flatten(config_cls())
    docs = describe(config_cls)
    types = _leaf_types(config_cls)
    values = {}
    for name, default in defaults.items():
        descriptor = ParameterDescriptor(name=prefix + name, description=docs.get(name, ""))
        try:
            if isinstance(default, list) and not default:
                item = (typing.get_args(types[name]) or (float,))[0]
                param_type = _LIST_TYPES.get(item, Parameter.Type.DOUBLE_ARRAY)
                descriptor.type = param_type.value
                param = node.declare_parameter(prefix + name, param_type, descriptor)
            else:
                param = node.declare_parameter(prefix + name, default, descriptor)
        except (InvalidParameterTypeException, ParameterException, TypeError) as exc:
            raise ConfigError(f"parameter {prefix + name}: {exc}") from exc
        value = param.value
        if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
            value = list(value.tolist() if hasattr(value, "tolist") else value)
        values[name] = [] if value is None and isinstance(default, list) else value
    return from_flat(config_cls, values)
