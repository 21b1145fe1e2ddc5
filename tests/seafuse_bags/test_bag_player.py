"""BagPlayer against real nodes over real DDS: lockstep determinism, rate timing, missing types."""

from __future__ import annotations

import json
import signal
import subprocess

from rclpy.qos import QoSProfile, QoSReliabilityPolicy, qos_profile_sensor_data
from std_msgs.msg import String

from seafuse_bags.ros.player import BagPlayer
from tests.helpers import PYTHON, ROOT, spin_until, start_process
from tests.seafuse_bags.bag_consumer_node import NODE_NAME, OUTPUT_TOPIC
from tests.seafuse_bags.bag_fixtures import IMAGE, write_camera_bag


def _start_consumer():
    return start_process([PYTHON, "-m", "tests.seafuse_bags.bag_consumer_node"], cwd=ROOT)


def _stop(proc) -> None:
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _replay(bag, node, executor, context) -> list[dict]:
    """Start a fresh consumer process, play the bag in lockstep, return the consumer's outputs."""
    proc = _start_consumer()
    try:
        return _replay_into(bag, node, executor, context)
    finally:
        _stop(proc)


def _replay_into(bag, node, executor, context) -> list[dict]:
    outputs: list[dict] = []
    sub = node.create_subscription(
        String,
        OUTPUT_TOPIC,
        lambda m: outputs.append(json.loads(m.data)),
        QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.RELIABLE),
    )
    player = BagPlayer(bag, lockstep=True, lockstep_nodes=(f"/{NODE_NAME}",), context=context, discovery_timeout_s=30)
    stats = player.run()
    spin_until(executor, lambda: len(outputs) >= stats.per_topic.get(IMAGE, 0), 10.0)
    node.destroy_subscription(sub)
    assert stats.acks_missing == 0, stats.missing
    assert stats.acks_rejected == 0
    assert stats.lockstep_nodes == [f"/{NODE_NAME}"]
    return outputs


def test_lockstep_replay_twice_gives_identical_output(tmp_path, ros_node):
    node, executor = ros_node
    # 1 ms between images but up to 50 ms of processing each: a timed replay of best-effort
    # images would drop some; lockstep must deliver all of them, in order, both times.
    bag = write_camera_bag(tmp_path / "cam", frames=12, period_s=0.001)
    first = _replay(bag, node, executor, node.context)
    second = _replay(bag, node, executor, node.context)
    assert [o["count"] for o in first] == list(range(1, 13))
    assert first == second


def test_cli_lockstep_auto_discovers_the_consumer(tmp_path):
    bag = write_camera_bag(tmp_path / "cam", frames=5, period_s=0.01)
    proc = _start_consumer()
    try:
        res = subprocess.run(
            ["seafuse", "bag", "play", str(bag), "--lockstep", "--discovery-timeout", "30"],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    finally:
        _stop(proc)
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"lockstep ['/{NODE_NAME}']: 5 acks, 0 missing" in res.stdout


def test_missing_acks_are_counted_and_playback_continues(tmp_path, ros_node):
    node, _ = ros_node
    from sensor_msgs.msg import Image

    from seafuse_msgs.msg import ProcessedAck
    from seafuse_ros.node import ACK_QOS, ACK_TOPIC

    # A node that looks like a lockstep consumer (ack publisher + image subscriber) but never acks.
    node.create_publisher(ProcessedAck, ACK_TOPIC, ACK_QOS)
    node.create_subscription(Image, IMAGE, lambda _m: None, qos_profile_sensor_data)
    bag = write_camera_bag(tmp_path / "cam", frames=3, period_s=0.01)
    player = BagPlayer(
        bag, lockstep=True, lockstep_nodes=(node.get_fully_qualified_name(),), ack_timeout_s=0.2, context=node.context
    )
    stats = player.run()
    assert stats.sent == 9 and stats.acks_missing == 3
    assert len(stats.missing) == 3 and stats.missing[0].startswith(f"{node.get_fully_qualified_name()} {IMAGE} ")
