"""Bag player: publishes a bag's raw CDR messages on live topics, timed or in lockstep.

Python API (tests, demo, replay benchmarks)::

    import rclpy
    from seafuse_bags.ros.player import BagPlayer

    rclpy.init()                      # or pass context=... for a private context
    stats = BagPlayer("bags/harbor", lockstep=True, lockstep_nodes=("/icp_aligner",)).run()
    assert stats.acks_missing == 0

`BagPlayer(bag_path, *, rate=1.0, lockstep=False, lockstep_nodes=(), topics=None, exclude=None,
remap=None, loop=False, start_offset_s=0.0, publish_clock=False, ack_timeout_s=10.0,
discovery_timeout_s=10.0, wait_for_subscribers=False, max_loops=None, recover=False, context=None,
node_name=...)`. `remap` {bag topic: live topic} publishes a bag topic under another name (a bag of
another robot: `{"/ouster/points": "/lidar/points"}`); `topics` and `exclude` name bag topics.
`.run() -> PlayStats` blocks until the bag is played (`loop=True`: until `.stop()` from another
thread, `max_loops`, or Ctrl-C). The player creates its own node and executor in `context` (the
default context if None; rclpy.init must have been called on it) and destroys them at the end, so
it works inside a process that already spins other nodes in other executors.

Timing: without lockstep, message i is sent at wall time t0 + (log_time_i - log_time_0) / rate.
Lockstep: timing is ignored; each message is sent as soon as every lockstep node that subscribes
to its topic has acknowledged the previous message on that topic, i.e. has published a
seafuse_msgs/ProcessedAck on /seafuse/ack with node = its fully qualified name, topic = the topic
and header.stamp = the message's header stamp (messages without a header: any stamp). A missing
ack after `ack_timeout_s` is warned about, counted in `PlayStats.acks_missing` and playback goes
on. A node must ack every input once it is done with it, where buffering it for later pairing
(e.g. an image waiting for its camera_info) counts as done: the player sends nothing else until
the ack arrives. `lockstep_nodes=()` means auto: every node that publishes on /seafuse/ack. Before the first
message the player waits (`discovery_timeout_s`) until the lockstep nodes are discovered and
every publisher is matched with the lockstep nodes' subscriptions on its topic.

QoS: publishers use the QoS recorded in the bag (sensor topics best-effort as offered); in
lockstep mode they offer RELIABLE instead, which still matches best-effort subscribers and also
reaches nodes that subscribe reliably. `--clock`
publishes rosgraph_msgs/Clock on /clock with each message's log time, for use_sim_time nodes.
A bag whose message types are not installed raises BagError naming the missing types.
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict, deque
from dataclasses import dataclass, field
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import QoSProfile, QoSReliabilityPolicy

from seafuse_bags.bagio import BagError, BagMessage, BagReader, header_stamp_ns
from seafuse_bags.ros.bag_qos import playback_qos
from seafuse_bags.ros.messages import UnknownMessageTypeError, message_class
from seafuse_ros.node import ACK_QOS, ACK_TOPIC

_MAX_MISSING_LISTED = 20


@dataclass
class PlayStats:
    """What a `BagPlayer.run()` did."""

    sent: int = 0
    """Messages published (all loops)."""
    skipped: int = 0
    """Bag messages not published (excluded topics, before the start offset)."""
    loops: int = 0
    """Completed passes over the bag."""
    acks_received: int = 0
    acks_rejected: int = 0
    """Acks with accepted=False (the node rejected the input; see its /diagnostics)."""
    acks_missing: int = 0
    """Expected acknowledgements that did not arrive within ack_timeout_s."""
    missing: list[str] = field(default_factory=list)
    """The first missing acknowledgements, as 'node topic stamp'."""
    lockstep_nodes: list[str] = field(default_factory=list)
    per_topic: dict[str, int] = field(default_factory=dict)
    wall_s: float = 0.0
    """Whole run, setup and discovery included, seconds."""
    play_s: float = 0.0
    """Time spent sending (all passes; no setup, discovery or final flush), seconds: the
    real-time factor is loops x bag_span_s / play_s."""
    bag_span_s: float = 0.0
    """Log-time span of the messages sent in one pass, seconds."""
    stopped: bool = False


def _fqn(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


class _AckBook:
    """Acks received so far, per (node, topic), consumed as messages get acknowledged."""

    def __init__(self) -> None:
        self._stamps: dict[tuple[str, str], deque[int]] = defaultdict(lambda: deque(maxlen=10_000))
        self.received = 0
        self.rejected = 0

    def add(self, msg) -> None:
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        self._stamps[(msg.node, msg.topic)].append(stamp)
        self.received += 1
        self.rejected += not msg.accepted

    def take(self, node: str, topic: str, stamp_ns: int | None) -> bool:
        """Consume one ack of `node` for `topic` with this stamp (any stamp when None)."""
        stamps = self._stamps.get((node, topic))
        if not stamps:
            return False
        if stamp_ns is None:
            stamps.popleft()
            return True
        try:
            stamps.remove(stamp_ns)
        except ValueError:
            return False
        return True


def live_topics(topics: dict[str, str], remap: dict[str, str], bag_path: Path) -> dict[str, str]:
    """{bag topic: the topic it is published on} under `remap` {bag topic: live topic}.

    Raises:
        BagError: a remapped topic is not among the played ones, a target is no absolute topic
            name, or two topics would be published on one name.
    """
    if unknown := sorted(set(remap) - set(topics)):
        raise BagError(f"--remap names topics that {bag_path} does not play: {', '.join(unknown)}")
    if bad := sorted(t for t in remap.values() if not t.startswith("/") or " " in t):
        raise BagError(f"--remap targets must be absolute topic names: {', '.join(bad)}")
    live = {t: remap.get(t, t) for t in topics}
    if len(set(live.values())) < len(live):
        clashes = sorted({name for name in live.values() if list(live.values()).count(name) > 1})
        raise BagError(f"--remap would publish two bag topics on {', '.join(clashes)}")
    return live


class BagPlayer:
    """Publish a bag on live topics; see the module docstring for the API and semantics."""

    def __init__(
        self,
        bag_path: str | Path,
        *,
        rate: float = 1.0,
        lockstep: bool = False,
        lockstep_nodes: tuple[str, ...] | list[str] = (),
        topics: list[str] | None = None,
        exclude: list[str] | None = None,
        remap: dict[str, str] | None = None,
        loop: bool = False,
        start_offset_s: float = 0.0,
        publish_clock: bool = False,
        ack_timeout_s: float = 10.0,
        discovery_timeout_s: float = 10.0,
        wait_for_subscribers: bool = False,
        max_loops: int | None = None,
        recover: bool = False,
        context=None,
        node_name: str = "seafuse_bag_player",
    ) -> None:
        if rate <= 0:
            raise ValueError(f"rate must be > 0, got {rate}")
        self.bag_path = Path(bag_path)
        self.rate = float(rate)
        self.lockstep = lockstep
        self.lockstep_nodes = [n if n.startswith("/") else f"/{n}" for n in lockstep_nodes]
        self.loop = loop
        self.max_loops = max_loops
        self.start_offset_ns = int(start_offset_s * 1e9)
        self.publish_clock = publish_clock
        self.ack_timeout_s = ack_timeout_s
        self.discovery_timeout_s = discovery_timeout_s
        self.wait_for_subscribers = wait_for_subscribers
        self.context = context
        self.node_name = node_name
        self._stop = threading.Event()
        self._reader = BagReader(self.bag_path, recover=recover)
        wanted = set(topics) if topics else set(self._reader.topics)
        wanted -= set(exclude or ())
        self.topics = {t: ty for t, ty in self._reader.topics.items() if t in wanted}
        if topics and (unknown := sorted(set(topics) - set(self._reader.topics))):
            raise BagError(f"topics not in bag {self.bag_path}: {', '.join(unknown)}")
        self._live = live_topics(self.topics, remap or {}, self.bag_path)
        self._classes = self._resolve_types()

    def _resolve_types(self) -> dict[str, type]:
        classes, missing = {}, defaultdict(list)
        for topic, msgtype in self.topics.items():
            try:
                classes[topic] = message_class(msgtype)
            except UnknownMessageTypeError:
                missing[msgtype].append(topic)
        if missing:
            listed = "; ".join(f"{ty} (topics {', '.join(ts)})" for ty, ts in sorted(missing.items()))
            raise BagError(
                f"cannot play {self.bag_path}: message types not installed here: {listed}. "
                "Install their packages or leave the topics out with --exclude."
            )
        return classes

    def stop(self) -> None:
        """Ask a running `run()` to return after the current message (thread-safe)."""
        self._stop.set()

    # -- setup ---------------------------------------------------------------------------------
    def _setup(self) -> None:
        self._node = rclpy.create_node(self.node_name, context=self.context)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self._node)
        self._log = self._node.get_logger()
        self._pubs = {}
        for topic in self.topics:
            qos = playback_qos(self._reader.topic_info[topic].qos)
            if self.lockstep:
                # Reliable offers match best-effort and reliable subscribers alike; a message
                # lost on the way would cost a missing ack and the replay's determinism.
                qos.reliability = QoSReliabilityPolicy.RELIABLE
            self._pubs[topic] = self._node.create_publisher(self._classes[topic], self._live[topic], qos)
        self._clock_pub = None
        if self.publish_clock:
            from rosgraph_msgs.msg import Clock

            self._clock_pub = self._node.create_publisher(Clock, "/clock", QoSProfile(depth=10))
            self._clock_msg = Clock()
        self._acks = _AckBook()
        self._subscribers: dict[str, list[str]] = {}
        if self.lockstep:
            from seafuse_msgs.msg import ProcessedAck

            self._ack_sub = self._node.create_subscription(ProcessedAck, ACK_TOPIC, self._acks.add, ACK_QOS)

    def _teardown(self) -> None:
        self._executor.shutdown(timeout_sec=0.5)
        self._node.destroy_node()
        self._reader.close()

    def _spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0 and not self._stop.is_set():
            self._executor.spin_once(timeout_sec=min(left, 0.05))

    def _wait(self, predicate, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline or self._stop.is_set():
                return bool(predicate())
            self._executor.spin_once(timeout_sec=0.01)
        return True

    # -- discovery -------------------------------------------------------------------------------
    def _ack_publishers(self) -> set[str]:
        infos = self._node.get_publishers_info_by_topic(ACK_TOPIC)
        return {_fqn(i.node_namespace, i.node_name) for i in infos}

    def _lockstep_subscribers(self, nodes: set[str]) -> dict[str, list[str]]:
        found = {}
        for topic in self.topics:
            infos = self._node.get_subscriptions_info_by_topic(self._live[topic])
            found[topic] = sorted({_fqn(i.node_namespace, i.node_name) for i in infos} & nodes)
        return found

    def _discover(self) -> None:
        """Wait until the lockstep nodes and their subscriptions are visible and matched."""
        if self.lockstep_nodes:
            wanted = set(self.lockstep_nodes)
            ok = self._wait(lambda: wanted <= self._ack_publishers(), self.discovery_timeout_s)
            if not ok:
                absent = sorted(wanted - self._ack_publishers())
                self._log.warning(f"lockstep nodes not discovered within {self.discovery_timeout_s}s: {absent}")
            nodes = wanted
        else:
            self._wait(lambda: bool(self._ack_publishers()), self.discovery_timeout_s)
            self._spin_for(0.5)  # let the remaining nodes of a suite show up too
            nodes = self._ack_publishers()
        self._wait(lambda: self._ack_sub.get_publisher_count() >= len(nodes), self.discovery_timeout_s)

        # A SeaFuseNode creates its ack publisher before its subscriptions (and may load a model
        # in between): wait until every lockstep node subscribes to a played topic, then a moment
        # more for the rest of its subscriptions.
        def all_subscribed() -> bool:
            subs = self._lockstep_subscribers(nodes)
            return all(any(n in s for s in subs.values()) for n in nodes)

        if self._wait(all_subscribed, self.discovery_timeout_s):
            self._spin_for(0.3)
        if not self._wait(self._publishers_matched(self._lockstep_subscribers(nodes)), self.discovery_timeout_s):
            unmatched = [t for t, p in self._pubs.items() if p.get_subscription_count() == 0]
            self._log.warning(
                f"publishers not matched with all lockstep subscriptions within {self.discovery_timeout_s}s "
                f"(QoS incompatible? a reliable subscriber cannot take a best-effort recording); unmatched: {unmatched}"
            )
        self._subscribers = self._lockstep_subscribers(nodes)
        self._stats.lockstep_nodes = sorted(nodes)
        idle = sorted(n for n in nodes if not any(n in s for s in self._subscribers.values()))
        if idle:
            self._log.warning(f"lockstep nodes subscribe to none of the played topics: {idle}")

    def _publishers_matched(self, subs: dict[str, list[str]]):
        def matched() -> bool:
            return all(self._pubs[t].get_subscription_count() >= len(n) for t, n in subs.items())

        return matched

    def _subscribers_matched(self) -> bool:
        """Every played topic has a subscriber and every subscription the graph shows is matched: a node
        that is not in lockstep (a trainer) must not miss the first messages while its readers match."""
        return all(
            0 < len(self._node.get_subscriptions_info_by_topic(self._live[t])) <= p.get_subscription_count()
            for t, p in self._pubs.items()
        )

    # -- playback --------------------------------------------------------------------------------
    def run(self) -> PlayStats:
        """Play the bag (see the module docstring); returns the statistics."""
        self._stats = PlayStats()
        started = time.monotonic()
        self._setup()
        try:
            if self.lockstep:
                self._discover()
            if self.wait_for_subscribers:
                self._wait(self._subscribers_matched, 10.0)
                self._spin_for(0.2)  # the subscriber side may match a moment after the publisher side
            while not self._stop.is_set():
                pass_started = time.monotonic()
                self._play_once()
                self._stats.play_s += time.monotonic() - pass_started
                self._stats.loops += 1
                if not self.loop or (self.max_loops is not None and self._stats.loops >= self.max_loops):
                    break
            self._spin_for(0.1)  # let the last messages leave before the publishers go away
        except (KeyboardInterrupt, ExternalShutdownException):
            self._stats.stopped = True
        finally:
            self._stats.stopped = self._stats.stopped or self._stop.is_set()
            self._stats.acks_received = self._acks.received
            self._stats.acks_rejected = self._acks.rejected
            self._stats.wall_s = time.monotonic() - started
            self._teardown()
        return self._stats

    def _play_once(self) -> None:
        first_log = None
        t0 = time.monotonic()
        offset_from = self._reader.start_ns + self.start_offset_ns
        for msg in self._reader.messages():
            if self._stop.is_set():
                return
            if msg.topic not in self._pubs or msg.log_time_ns < offset_from:
                self._stats.skipped += 1
                continue
            if first_log is None:
                first_log = msg.log_time_ns
            if not self.lockstep:
                self._spin_until(t0 + (msg.log_time_ns - first_log) / 1e9 / self.rate)
            self._send(msg)
            self._stats.bag_span_s = (msg.log_time_ns - first_log) / 1e9

    def _spin_until(self, target: float) -> None:
        while (left := target - time.monotonic()) > 0.002:
            self._executor.spin_once(timeout_sec=min(left - 0.002, 0.05))
        while time.monotonic() < target:
            pass  # the last 2 ms: spin_once overshoots more than this

    def _send(self, msg: BagMessage) -> None:
        if self._clock_pub is not None:
            self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = divmod(msg.log_time_ns, 1_000_000_000)
            self._clock_pub.publish(self._clock_msg)
        self._pubs[msg.topic].publish(msg.data)
        self._stats.sent += 1
        self._stats.per_topic[msg.topic] = self._stats.per_topic.get(msg.topic, 0) + 1
        if self.lockstep and self._subscribers.get(msg.topic):
            self._await_acks(msg)

    def _await_acks(self, msg: BagMessage) -> None:
        stamp = header_stamp_ns(msg.msgtype, msg.data)
        pending = set(self._subscribers[msg.topic])

        def done() -> bool:
            for node in list(pending):
                if self._acks.take(node, self._live[msg.topic], stamp):
                    pending.discard(node)
            return not pending

        if self._wait(done, self.ack_timeout_s):
            return
        self._stats.acks_missing += len(pending)
        for node in sorted(pending):
            if len(self._stats.missing) < _MAX_MISSING_LISTED:
                self._stats.missing.append(f"{node} {msg.topic} {stamp}")
        self._log.warning(
            f"no ack within {self.ack_timeout_s}s from {sorted(pending)} for {msg.topic} stamp {stamp}; continuing"
        )
