"""Bag recorder: subscribes raw (CDR bytes) to live topics and writes a rosbag2/MCAP bag.

Python API::

    rec = BagRecorder("out/run1", topics=["/lidar/points"], regex=r"^/camera/.*", compression=True)
    rec.run(duration_s=10.0)   # or run() until stop() / Ctrl-C; the bag is closed on return
    print(rec.stats.per_topic)

Topics are matched by name (`topics`), by regular expression (`regex`, re.search) or all
(`all_topics`); /rosout and /parameter_events only when named explicitly. A topic is subscribed
once it has a publisher (the graph is re-checked every `discovery_period_s`), with a QoS
compatible with every offered profile, and those offered profiles are stored in the bag, so the
player republishes best-effort topics best-effort. Messages are written with their receive time.

Crash safety: rosbags' MCAP writer emits a chunk every ~1 MiB; the recorder flushes each one to
the OS, so a recorder killed with SIGKILL leaves an MCAP file (without summary/metadata.yaml)
whose completed chunks `BagReader(path, recover=True)` reads back.

Full disk: the first message the disk cannot take ends the recording. The recorder logs the cause
once, stops, closes the bag with every message written before (space for the close is reserved as
the bag grows, `seafuse_bags.bag_space`) and `run()` returns stats whose `disk_full` says why; the
messages that arrived after it are counted in `dropped`. The CLI then exits with `EXIT_DISK_FULL`.
"""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor

from seafuse_bags.bagio import BagDiskFullError, BagError, BagWriter
from seafuse_bags.ros.bag_qos import subscription_qos, to_bag_qos
from seafuse_bags.ros.messages import UnknownMessageTypeError, message_class

HIDDEN_TOPICS = frozenset({"/rosout", "/parameter_events"})
"""Recorded only when named explicitly (not by a regex or all_topics)."""


@dataclass
class RecordStats:
    """What a recorder has written so far."""

    messages: int = 0
    bytes: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    skipped_topics: dict[str, str] = field(default_factory=dict)
    """Matching topics that could not be recorded, with the reason (e.g. type not installed)."""
    disk_full: str = ""
    """Why the recording ended early on a full disk (empty when it did not)."""
    dropped: int = 0
    """Messages received but not written because the disk was full."""


class BagRecorder:
    """Record live topics into a bag; see the module docstring."""

    def __init__(
        self,
        bag_path: str | Path,
        *,
        topics: Sequence[str] = (),
        regex: str | None = None,
        all_topics: bool = False,
        exclude_regex: str | None = None,
        compression: bool = False,
        max_size_bytes: int | None = None,
        max_duration_ns: int | None = None,
        discovery_period_s: float = 0.2,
        context=None,
        node_name: str = "seafuse_bag_recorder",
    ) -> None:
        if not (topics or regex or all_topics):
            raise ValueError("nothing to record: give topics, a regex or all_topics=True")
        self.topics = set(topics)
        self.regex = re.compile(regex) if regex else None
        self.exclude = re.compile(exclude_regex) if exclude_regex else None
        self.all_topics = all_topics
        self.discovery_period_s = discovery_period_s
        self.context = context
        self.node_name = node_name
        self.stats = RecordStats()
        self._writer = BagWriter(
            bag_path, compression=compression, max_size_bytes=max_size_bytes, max_duration_ns=max_duration_ns
        )
        self._subs: dict[str, object] = {}
        self._stop = threading.Event()
        self._ready = threading.Event()

    @property
    def path(self) -> Path:
        return self._writer.path

    def stop(self) -> None:
        """Make `run()` return (thread-safe); the bag is closed by run() itself."""
        self._stop.set()

    def wait_until_subscribed(self, topics: Sequence[str], timeout_s: float = 10.0) -> bool:
        """Block (from another thread) until `run()` has subscribed to all these topics."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self._ready.is_set() and set(topics) <= set(self._subs):
                return True
            time.sleep(0.02)
        return False

    def _wanted(self, topic: str) -> bool:
        if topic in self.topics:
            return True
        if topic in HIDDEN_TOPICS or (self.exclude and self.exclude.search(topic)):
            return False
        return self.all_topics or bool(self.regex and self.regex.search(topic))

    def _discover(self) -> None:
        for topic, types in self._node.get_topic_names_and_types():
            if topic in self._subs or topic in self.stats.skipped_topics or not self._wanted(topic):
                continue
            publishers = self._node.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # only subscribers so far: the offered QoS is not known yet
            self._subscribe(topic, types[0], [p.qos_profile for p in publishers])

    def _subscribe(self, topic: str, msgtype: str, offered: list) -> None:
        try:
            cls = message_class(msgtype)
            self._writer.add_topic(topic, msgtype, qos=[to_bag_qos(q) for q in offered])
        except (UnknownMessageTypeError, BagError) as exc:
            self.stats.skipped_topics[topic] = str(exc)
            self._node.get_logger().warning(f"not recording {topic}: {exc}")
            return

        def on_message(data: bytes, topic=topic, msgtype=msgtype) -> None:
            if self.stats.disk_full:
                self.stats.dropped += 1
                return
            try:
                self._writer.write(topic, msgtype, time.time_ns(), data)
                self._writer.flush()
            except BagDiskFullError as exc:
                if exc.written:
                    self._count(topic, data)
                self._on_disk_full(topic, exc)
                return
            self._count(topic, data)

        qos = subscription_qos(offered)
        self._subs[topic] = self._node.create_subscription(cls, topic, on_message, qos, raw=True)
        self._node.get_logger().info(f"recording {topic} ({msgtype}, {qos.reliability.name.lower()})")

    def _count(self, topic: str, data: bytes) -> None:
        self.stats.messages += 1
        self.stats.bytes += len(data)
        self.stats.per_topic[topic] = self.stats.per_topic.get(topic, 0) + 1

    def _on_disk_full(self, topic: str, exc: BagDiskFullError) -> None:
        self.stats.disk_full = f"{exc} (on a message on {topic})"
        self.stats.dropped += 0 if exc.written else 1
        self._node.get_logger().error(
            f"{self.stats.disk_full}: stopping; closing the bag with the {self.stats.messages} messages written"
        )
        self._stop.set()

    def run(self, duration_s: float | None = None) -> RecordStats:
        """Record until stop(), Ctrl-C or `duration_s` seconds have passed; closes the bag."""
        self._node = rclpy.create_node(self.node_name, context=self.context)
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self._node)
        self._writer.open()
        deadline = None if duration_s is None else time.monotonic() + duration_s
        next_discovery = 0.0
        try:
            while not self._stop.is_set() and (deadline is None or time.monotonic() < deadline):
                if time.monotonic() >= next_discovery:
                    self._discover()
                    self._ready.set()
                    next_discovery = time.monotonic() + self.discovery_period_s
                executor.spin_once(timeout_sec=0.05)
        except KeyboardInterrupt:
            pass
        finally:
            self._writer.close()
            executor.shutdown(timeout_sec=0.5)
            self._node.destroy_node()
        return self.stats
