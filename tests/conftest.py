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


def pytest_terminal_summary(terminalreporter) -> None:
    """When third-party data sets are absent, say how many tests skipped for it and where they were looked for."""
    from tests.helpers import DATA_SKIP, REAL_DATA

    skipped = [r for r in terminalreporter.stats.get("skipped", []) if DATA_SKIP in str(getattr(r, "longrepr", ""))]
    if skipped:
        terminalreporter.write_line(
            f"{len(skipped)} tests skipped: third-party data not found under {REAL_DATA} "
            "(set SEAFUSE_DATA to the folder with srif/, small_gicp/, ouster_os1_128/, astyx_hires2019/; README, Development)"
        )
