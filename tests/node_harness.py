"""The test side of a SeaFuse node running as its own process over real DDS.

`NodeHarness` publishes the node's inputs (RELIABLE, so no test message is lost to best-effort
matching), collects the lockstep acks the node sends for every input it handled, its latest
/diagnostics values and the messages of the outputs a test watches. Shared by the node tests and
the fuzz suite so they all wait for the same evidence: the node's ack of the message they sent.
"""

from __future__ import annotations

import threading

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, QoSReliabilityPolicy

from seafuse_bags.ros.messages import message_class
from seafuse_ros.convert import time_to_ns
from seafuse_ros.node import ACK_QOS, ACK_TOPIC
from tests.helpers import spin_until


class NodeHarness:
    """Publishers for `inputs` {topic: msg class}, subscribers for `outputs` {topic: msg class}."""

    def __init__(self, node, executor, *, node_name: str, inputs: dict, outputs: dict | None = None, depth: int = 50):
        self.node, self.executor, self.node_name = node, executor, node_name
        self.acks: list = []
        self.diag: dict[str, str] = {}
        self.levels: list[tuple[int, str]] = []
        """(level, message) of every /diagnostics status the node published, in arrival order."""
        self.received: dict[str, list] = {topic: [] for topic in outputs or {}}
        qos = QoSProfile(depth=depth, reliability=QoSReliabilityPolicy.RELIABLE)
        self.pubs = {topic: node.create_publisher(cls, topic, qos) for topic, cls in inputs.items()}
        ack_type = message_class("seafuse_msgs/msg/ProcessedAck")
        self.ack_sub = node.create_subscription(ack_type, ACK_TOPIC, self.acks.append, ACK_QOS)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        for topic, cls in (outputs or {}).items():
            node.create_subscription(cls, topic, self.received[topic].append, depth)

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            if status.name.endswith("/" + self.node_name):
                self.diag = {kv.key: kv.value for kv in status.values}
                self.levels.append((int.from_bytes(status.level, "little"), status.message))

    # -- readiness -------------------------------------------------------------------------------
    def matched(self) -> bool:
        """The node subscribes to every input and its ack publisher matched ours."""
        inputs = all(p.get_subscription_count() > 0 for p in self.pubs.values())
        return inputs and self.ack_sub.get_publisher_count() > 0

    def wait_ready(self, timeout_s: float = 90.0) -> None:
        """Until the node is matched and has published /diagnostics (it finished starting)."""
        up = spin_until(self.executor, lambda: self.matched() and bool(self.diag), timeout_s)
        assert up, f"{self.node_name} did not come up within {timeout_s} s"

    # -- inputs and their acks -------------------------------------------------------------------
    def handled(self, topic: str) -> int:
        return sum(1 for a in self.acks if a.topic == topic)

    def rejects(self, topic: str) -> int:
        return sum(1 for a in self.acks if a.topic == topic and not a.accepted)

    def send(self, topic: str, msg, *, timeout_s: float = 30.0):
        """Publish and wait for the node's ack of this stamp on this topic; returns the ack."""
        before, stamp = len(self.acks), time_to_ns(msg.header.stamp)

        def ack():
            return next(
                (a for a in self.acks[before:] if a.topic == topic and time_to_ns(a.header.stamp) == stamp), None
            )

        self.pubs[topic].publish(msg)
        assert spin_until(self.executor, lambda: ack() is not None, timeout_s), f"no ack for {topic} @ {stamp}"
        return ack()

    def send_expecting(self, topic: str, msg, *, reject: bool, timeout_s: float = 20.0) -> bool:
        """Publish; True once one more ack (a rejecting one when `reject`) arrived on this topic.

        Counts acks instead of matching the stamp: malformed messages may carry duplicated or
        absurd stamps, and what matters is that the node answered this message at all."""
        count = self.rejects if reject else self.handled
        before = count(topic)
        self.pubs[topic].publish(msg)
        return spin_until(self.executor, lambda: count(topic) > before, timeout_s)

    # -- outputs and diagnostics -----------------------------------------------------------------
    def output_at(self, topic: str, stamp_ns: int, timeout_s: float = 20.0):
        """The first message on output `topic` stamped `stamp_ns`."""
        hits = lambda: [m for m in self.received[topic] if time_to_ns(m.header.stamp) == stamp_ns]  # noqa: E731
        assert spin_until(self.executor, lambda: bool(hits()), timeout_s), f"no {topic} for stamp {stamp_ns}"
        return hits()[0]

    def next_level(self, timeout_s: float = 10.0) -> tuple[int, str]:
        """(level, message) of the node's next /diagnostics publication after this call."""
        before = len(self.levels)
        assert spin_until(self.executor, lambda: len(self.levels) > before, timeout_s), "no /diagnostics"
        return self.levels[-1]

    def counter(self, key: str, value: str, timeout_s: float = 10.0) -> bool:
        """True once the node's /diagnostics report `key` == `value`."""
        return spin_until(self.executor, lambda: self.diag.get(key) == value, timeout_s)


def play_lockstep(harness: NodeHarness, bag, *, topics: list[str]):
    """Play `topics` of `bag` in lockstep with the harnessed node while the harness keeps spinning
    in a thread (its subscriptions collect the node's outputs meanwhile); returns the PlayStats."""
    from seafuse_bags.ros.player import BagPlayer

    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            harness.executor.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        player = BagPlayer(
            str(bag), lockstep=True, lockstep_nodes=("/" + harness.node_name,), topics=topics,
            context=harness.node.context,
        )  # fmt: skip
        return player.run()
    finally:
        stop.set()
        spinner.join()
