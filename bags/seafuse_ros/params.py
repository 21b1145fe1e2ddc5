"""Declare ROS parameters from a config dataclass and read the validated config back.

A config class without `USER_PARAMETERS` gets one parameter per leaf field. One with it
(seafuse_common.profiles) gets `profile` and its user-facing fields only: the profile's values are those
parameters' defaults and set every other field; a parameter given to the node that it does not declare
is refused, so a params file still setting an algorithm field fails at start instead of being ignored.
"""

from __future__ import annotations

import typing

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.parameter import Parameter

from seafuse_common.config import ConfigError, describe, flatten, from_flat, leaf_types
from seafuse_common.profiles import PROFILE, not_declared_message

# An empty list default carries no type: declare such parameters with an explicit array type.
_LIST_TYPES = {
    float: Parameter.Type.DOUBLE_ARRAY,
    int: Parameter.Type.INTEGER_ARRAY,
    str: Parameter.Type.STRING_ARRAY,
    bool: Parameter.Type.BOOL_ARRAY,
}
_ROS_OWN = ("qos_overrides.",)
"""Prefixes of parameters rclpy itself reads (QoS overrides), never refused."""


def _declare(node, name: str, default, doc: str, ftype) -> typing.Any:
    """Declare one parameter and return its value (lists as lists); ConfigError naming it on a bad override."""
    descriptor = ParameterDescriptor(name=name, description=doc)
    try:
        if isinstance(default, list) and not default:
            item = (typing.get_args(ftype) or (float,))[0]
            param_type = _LIST_TYPES.get(item, Parameter.Type.DOUBLE_ARRAY)
            descriptor.type = param_type.value
            param = node.declare_parameter(name, param_type, descriptor)
        else:
            param = node.declare_parameter(name, default, descriptor)
    except (InvalidParameterTypeException, ParameterException, TypeError) as exc:
        raise ConfigError(f"parameter {name}: {exc}") from exc
    value = param.value
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        value = list(value.tolist() if hasattr(value, "tolist") else value)
    return [] if value is None and isinstance(default, list) else value


def declare_config(node, config_cls: type, *, prefix: str = ""):
    """Declare config_cls's ROS parameters (dotted names, docstrings as descriptions), then build and
    validate the config: every leaf field, or with `USER_PARAMETERS` `profile` and the user-facing fields.

    Raises ConfigError naming the parameter when an override has the wrong type or a value is out of
    range, naming the key of a bad profile, or naming parameters given to the node that it does not declare.
    """
    surface = getattr(config_cls, "USER_PARAMETERS", None)
    if surface is not None:
        return _declare_user_parameters(node, config_cls, surface)
    docs, types = describe(config_cls), leaf_types(config_cls)
    values = {
        name: _declare(node, prefix + name, default, docs.get(name, ""), types[name])
        for name, default in flatten(config_cls()).items()
    }
    return from_flat(config_cls, values)


def _declare_user_parameters(node, config_cls: type, surface):
    surface.check(config_cls)
    docs, types = describe(config_cls), leaf_types(config_cls)
    profile = _declare(node, PROFILE, config_cls().profile, docs.get(PROFILE, ""), str)
    set_by_profile = surface.profile_values(config_cls, profile)
    values = {**flatten(config_cls()), **set_by_profile, PROFILE: profile}
    for name in surface.names:
        values[name] = _declare(node, name, values[name], docs.get(name, ""), types[name])
    refused = undeclared_overrides(node)
    if refused:
        raise ConfigError(not_declared_message(config_cls, refused))
    if set_by_profile:
        lines = "".join(f"\n  {k}: {v!r}" for k, v in set_by_profile.items())
        node.get_logger().info(f"profile {profile!r} sets:{lines}")
    return from_flat(config_cls, values)


def undeclared_overrides(node) -> list[str]:
    """Names of the parameters given to the node (command line, params files, overrides) it has not declared."""
    overrides = getattr(node, "_parameter_overrides", {})  # rclpy keeps them there; no public accessor
    return sorted(n for n in overrides if not node.has_parameter(n) and not n.startswith(_ROS_OWN))
