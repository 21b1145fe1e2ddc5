"""Every seafuse_msgs type goes through real DDS between two separate processes."""

import signal
from pathlib import Path

import pytest
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from tests.helpers import PYTHON, spin_until, start_process
from tests.seafuse_msgs import publish_all

HERE = Path(__file__).parent


@pytest.fixture
def publisher_process():
    proc = start_process([PYTHON, str(HERE / "publish_all.py")])
    yield proc
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except Exception:
        proc.kill()
        raise
    assert proc.returncode == 0, proc.stdout.read()


def test_every_type_crosses_processes(ros_node, publisher_process):
    node, executor = ros_node
    expected = publish_all.samples()
    received = {}
    qos = QoSProfile(
        depth=10, reliability=QoSReliabilityPolicy.RELIABLE, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL
    )
    for name, msg in expected.items():
        node.create_subscription(type(msg), f"/test/{name}", lambda m, n=name: received.setdefault(n, m), qos)
    assert spin_until(executor, lambda: len(received) == len(expected), timeout_s=20.0), sorted(received)
    for name, msg in expected.items():
        # float32 fields arrive rounded: compare against the CDR round trip of what was sent.
        sent = deserialize_message(serialize_message(msg), type(msg))
        assert received[name] == sent, name
    assert received["BevBoxArray"].boxes[0].label == "buoy"
    assert received["Registration"].degenerate is True
    assert list(received["Correspondences"].inliers) == [True, False]
