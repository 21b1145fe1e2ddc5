"""rclpy message classes by type name, and CDR (de)serialisation for bag I/O."""

from __future__ import annotations

import importlib

from rclpy.serialization import deserialize_message, serialize_message


class UnknownMessageTypeError(LookupError):
    """The message type's Python package is not installed (e.g. 'vision_msgs/msg/Detection2D')."""


def type_name(msg_or_cls) -> str:
    """'sensor_msgs/msg/Image' for a message instance or class."""
    cls = msg_or_cls if isinstance(msg_or_cls, type) else type(msg_or_cls)
    package = cls.__module__.split(".")[0]
    return f"{package}/msg/{cls.__name__}"


def message_class(name: str):
    """Message class for 'pkg/msg/Type' (also accepts 'pkg/Type')."""
    parts = name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3:
        raise UnknownMessageTypeError(f"malformed message type name {name!r}")
    try:
        module = importlib.import_module(f"{parts[0]}.{parts[1]}")
        return getattr(module, parts[2])
    except (ImportError, AttributeError) as exc:
        raise UnknownMessageTypeError(f"message type {name!r} is not available: {exc}") from exc


def serialize(msg) -> bytes:
    """CDR bytes of an rclpy message."""
    return serialize_message(msg)


def deserialize(data: bytes, name: str):
    """rclpy message of type `name` from CDR bytes."""
    return deserialize_message(data, message_class(name))
