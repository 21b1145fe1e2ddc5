"""Shared fixtures. Each test session uses its own ROS_DOMAIN_ID so parallel runs on one machine
(and a developer's running nodes) never see each other's traffic."""

from __future__ import annotations

import os
import random

import pytest

os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(10, 99)))
# Keep DDS discovery on this host: tests never talk to other machines.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


@pytest.fixture
def ros_node(request):
    """An rclpy node in its own context; yields (node, executor), shuts both down afterwards."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context)
    safe = "".join(c if c.isalnum() else "_" for c in request.node.name)[:40]
    node = rclpy.create_node(f"test_{safe}", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)
