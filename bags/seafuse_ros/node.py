"""Base class and Jazzy-safe main() for SeaFuse nodes.

`SeaFuseNode` declares the node's config dataclass as ROS parameters (validated, logged),
publishes /diagnostics at a fixed period, rejects bad input with a throttled warning and a
counter, and acknowledges every input on /seafuse/ack for lockstep replay.

Every subscription made through `create_subscription` is guarded, so each node gets the same
input hygiene without repeating it in its callbacks:
- stamps (messages with a std_msgs/Header) are checked per topic by `seafuse_common.stamps`:
  duplicates, small backward steps and stamps far in the future are rejected before the callback
  runs; a large backward jump (looped replay) calls `on_time_jump(topic, stamp_ns)` — override it
  to reset maps, buffers and pairing queues — and then delivers the message;
- a frame_id other than the topic's expected one (`node.expected_frames`, else the first one
  seen on the topic) is rejected as "unexpected_frame_id";
- an exception escaping a callback is caught, logged (throttled) and counted as
  "internal_error" instead of killing the node.
Set `node.stamp_guard:=false` to disable the stamp checks (e.g. for a source that legitimately
re-sends a stamp).

Silent inputs: /diagnostics reports every subscribed topic's age ("in TOPIC age_s", by the node
clock and by header stamps, `seafuse_common.diagnostics.InputAges`) and the level rises to WARN past
`node.stale_warn_s` and to ERROR past `node.stale_error_s` for a topic that delivered before;
`input_stale(topic)` (by header stamps only, so deterministic in a replay) lets a node fall back
meanwhile. Subscribe with `graded_age=False` for event
topics that are quiet by design. Named faults (`diag.set_fault`) raise the level too.

Output age: `publish_counted` reports per output topic how old the input behind each published
message is ("out TOPIC age_ms.p50/p95/max": publish time by the node clock minus the message's
header stamp, clock offset removed, `InputAges.output_age_s`), so a starved node that queues stale
inputs instead of dropping them shows it.
"""

from __future__ import annotations

import faulthandler
import signal
import sys
import time
import traceback
from dataclasses import dataclass, field

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy

from seafuse_common.config import ConfigError, format_config, require
from seafuse_common.diagnostics import InputAges, NodeDiagnostics, WarnThrottle
from seafuse_common.stamps import StampGuard, StampVerdict
from seafuse_ros.convert import make_header
from seafuse_ros.params import declare_config
from seafuse_ros.teardown import TeardownDeadline

ACK_TOPIC = "/seafuse/ack"
TEARDOWN_TIMEOUT_S = 8.0
"""Longest the middleware teardown (destroy_node, try_shutdown) may take in spin_nodes."""
# Acks must not be lost: reliable, deep enough for a burst of inputs.
ACK_QOS = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=QoSReliabilityPolicy.RELIABLE,
    durability=QoSDurabilityPolicy.VOLATILE,
)


@dataclass
class NodeCommonConfig:
    """Parameters every SeaFuse node has, besides its algorithm config."""

    diagnostics_period_s: float = 1.0
    """Period of /diagnostics publications, seconds."""
    warn_throttle_s: float = 5.0
    """Minimum interval between two warnings for the same rejection reason, seconds."""
    stamp_guard: bool = True
    """Reject duplicate, out-of-order and far-future header stamps on every subscription."""
    time_jump_reset_s: float = 1.0
    """A stamp this much (s) or more before the previous one is a replay loop: reset, not reject."""
    max_future_s: float = 120.0
    """Stamps more than this (s) ahead of the node clock are rejected."""
    expected_frames: list[str] = field(default_factory=list)
    """'topic=frame_id' pairs: another frame_id on that topic is rejected; unlisted topics lock onto their first."""
    stale_warn_s: float = 2.0
    """An input silent this long (s, node clock or header stamps) raises /diagnostics to WARN; > 0."""
    stale_error_s: float = 10.0
    """An input silent this long (s) raises /diagnostics to ERROR; > stale_warn_s."""

    def validate(self) -> None:
        require(self.diagnostics_period_s > 0, "node.diagnostics_period_s must be > 0")
        require(self.stale_warn_s > 0, "node.stale_warn_s must be > 0")
        require(self.stale_error_s > self.stale_warn_s, "node.stale_error_s must be > node.stale_warn_s")
        require(self.warn_throttle_s >= 0, "node.warn_throttle_s must be >= 0")
        require(self.time_jump_reset_s > 0, "node.time_jump_reset_s must be > 0")
        require(self.max_future_s > 0, "node.max_future_s must be > 0")
        for entry in self.expected_frames:
            require(
                entry.count("=") == 1 and all(entry.split("=")),
                f"node.expected_frames: {entry!r} is not 'topic=frame_id'",
            )


class SeaFuseNode(Node):
    """A Node with a typed config, /diagnostics, throttled rejections and lockstep acks."""

    def __init__(self, node_name: str, *, config_cls: type | None = None, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.common = declare_config(self, NodeCommonConfig, prefix="node.")
        self.config = declare_config(self, config_cls) if config_cls is not None else None
        if self.config is not None:
            self.get_logger().info(f"effective config ({config_cls.__name__}):\n{format_config(self.config)}")
        self.diag = NodeDiagnostics()
        self.input_ages = InputAges(self.common.stale_warn_s, self.common.stale_error_s)
        self._throttle = WarnThrottle(self.common.warn_throttle_s)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._ack_pub = self.create_publisher(_ack_type(), ACK_TOPIC, ACK_QOS)
        self._diag_timer = self.create_timer(self.common.diagnostics_period_s, self.publish_diagnostics)
        self._started = time.monotonic()
        self._stamp_guards: dict[str, StampGuard] = {}
        self._frames: dict[str, str] = dict(e.split("=") for e in self.common.expected_frames)

    # -- guarded subscriptions ----------------------------------------------------------------
    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        """rclpy's create_subscription with the stamp guard, exception guard and input age (module doc)."""
        graded_age = kwargs.pop("graded_age", True)
        if kwargs.get("raw"):
            return super().create_subscription(msg_type, topic, callback, qos_profile, **kwargs)
        self.input_ages.watch(topic, graded=graded_age)

        def guarded(msg):
            stamp_ns = _header_stamp_ns(msg)
            if stamp_ns is not None and self.common.stamp_guard and not self._header_ok(topic, msg.header, stamp_ns):
                return
            self.input_ages.arrived(topic, self.get_clock().now().nanoseconds, stamp_ns)
            try:
                callback(msg)
            except Exception as exc:  # the node must survive any single bad message
                self.reject(topic, "internal_error", f"{type(exc).__name__}: {exc}", stamp_ns=stamp_ns or 0)

        return super().create_subscription(msg_type, topic, guarded, qos_profile, **kwargs)

    def _header_ok(self, topic: str, header, stamp_ns: int) -> bool:
        return self._frame_ok(topic, header.frame_id, stamp_ns) and self._stamp_ok(topic, stamp_ns)

    def _frame_ok(self, topic: str, frame_id: str, stamp_ns: int) -> bool:
        expected = self._frames.setdefault(topic, frame_id) if frame_id else self._frames.get(topic)
        if not frame_id or frame_id == expected:
            return True
        self.diag.received(topic)
        self.reject(topic, "unexpected_frame_id", f"frame_id {frame_id!r}, expected {expected!r}", stamp_ns=stamp_ns)
        return False

    def _stamp_ok(self, topic: str, stamp_ns: int) -> bool:
        guard = self._stamp_guards.setdefault(
            topic, StampGuard(time_jump_reset_s=self.common.time_jump_reset_s, max_future_s=self.common.max_future_s)
        )
        last_ns = guard.last_ns
        verdict = guard.check(stamp_ns, self.get_clock().now().nanoseconds)
        if verdict is StampVerdict.RESET:
            self.get_logger().info(f"{topic}: stamp jumped back {(last_ns - stamp_ns) / 1e9:.3f} s: resetting state")
            self.input_ages.reset()
            self.on_time_jump(topic, stamp_ns)
            return True
        if verdict is not StampVerdict.OK:
            self.diag.received(topic)
            detail = f"stamp {stamp_ns / 1e9:.6f} s vs previous {(last_ns or 0) / 1e9:.6f} s (SeaFuseNode stamp guard)"
            self.reject(topic, verdict.value, detail, stamp_ns=stamp_ns)
            return False
        return True

    def on_time_jump(self, topic: str, stamp_ns: int) -> None:
        """Called when `topic`'s stamps jump backwards (looped replay): override to reset state."""

    def input_stale(self, topic: str) -> bool:
        """True when `topic` delivered before and the other inputs' stamps have moved on past it by more
        than node.stale_warn_s (stamps only, so a fallback on it replays deterministically)."""
        return self.input_ages.stale(topic)

    # -- input bookkeeping --------------------------------------------------------------------
    def reject(self, topic: str, reason: str, detail: str = "", *, stamp_ns: int = 0) -> None:
        """Count a rejected input under `reason`, warn (throttled per reason), and ack it."""
        self.diag.rejected(topic, reason)
        warn, suppressed = self._throttle.allow(reason)
        if warn:
            extra = f" ({suppressed} more since last warning)" if suppressed else ""
            self.get_logger().warning(f"rejected message on {topic}: {reason}: {detail}{extra}")
        self.ack(topic, stamp_ns, accepted=False)

    def ack(self, topic: str, stamp_ns: int, *, accepted: bool = True) -> None:
        """Tell a lockstep player that the input with this stamp has been handled."""
        msg = _ack_type()(
            header=make_header(stamp_ns, ""), node=self.get_fully_qualified_name(), topic=topic, accepted=accepted
        )
        self._ack_pub.publish(msg)

    def publish_counted(self, publisher, msg) -> None:
        """Publish and count the message under the publisher's topic, with its output age (module doc)."""
        stamp_ns = _header_stamp_ns(msg)
        now_ns = self.get_clock().now().nanoseconds
        age_s = None if stamp_ns is None else self.input_ages.output_age_s(stamp_ns, now_ns)
        publisher.publish(msg)
        self.diag.published(publisher.topic_name, age_s)

    # -- diagnostics ---------------------------------------------------------------------------
    def diagnostic_level(self, stale: tuple[int, str] = (0, "")) -> tuple[int, str]:
        """The worst of the faults, the `stale` inputs' (level, message) and rejected inputs (WARN)."""
        if self.diag.level_override is not None:
            return self.diag.level_override
        rejected = self.diag.total_rejected()
        found = [self.diag.worst_fault() or (0, ""), stale, (1 if rejected else 0, f"{rejected} input(s) rejected")]
        level = max(lv for lv, _ in found)
        if level == 0:
            return 0, "ok"
        return level, "; ".join(m for lv, m in found if lv == level and m)

    def publish_diagnostics(self) -> None:
        stale_level, stale_message, ages = self.input_ages.grade(self.get_clock().now().nanoseconds)
        level, message = self.diagnostic_level((stale_level, stale_message))
        values = self.diag.snapshot()
        values.update(ages)
        values["uptime_s"] = f"{time.monotonic() - self._started:.1f}"
        status = DiagnosticStatus(
            level=bytes([level]),
            name=f"seafuse: {self.get_fully_qualified_name()}",
            message=message,
            hardware_id=self.get_name(),
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        out = DiagnosticArray(status=[status])
        out.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(out)


def _header_stamp_ns(msg) -> int | None:
    header = getattr(msg, "header", None)
    stamp = getattr(header, "stamp", None)
    if stamp is None:
        return None
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _ack_type():
    from seafuse_msgs.msg import ProcessedAck

    return ProcessedAck


class GracefulSigint:
    """The Python-level SIGINT handler of a SeaFuse node process, installed before rclpy.init().

    rclpy's own handler (installed by init, chaining to this one) shuts the context down on SIGINT,
    so spin() ends at its next wait with ExternalShutdownException, between two callbacks. Python's
    default handler would in addition raise KeyboardInterrupt wherever the main thread is: inside a
    callback, or between taking and releasing one of the executor's locks, which then deadlocks the
    teardown. So the first SIGINT raises nothing; a second one (someone insists) raises
    KeyboardInterrupt as usual.
    """

    def __init__(self) -> None:
        self.received = 0

    def __call__(self, _signum, _frame) -> None:
        self.received += 1
        if self.received > 1:
            raise KeyboardInterrupt

    @classmethod
    def install(cls) -> GracefulSigint:
        handler = cls()
        signal.signal(signal.SIGINT, handler)
        return handler


def run_node(node_cls, args=None, *, threads: int = 1) -> int:
    """Jazzy-style main: rclpy.init(), spin, clean shutdown on SIGINT/SIGTERM.

    Returns the process exit code: 0 on a clean shutdown, 2 when the parameters are invalid,
    1 when ROS itself cannot start the node (e.g. a missing SROS2 enclave), with one line saying so.
    """
    label = _label(node_cls)
    # A node that hangs (e.g. ignores SIGINT/SIGTERM at shutdown) can be asked where it is:
    # SIGUSR1 prints every thread's Python stack to stderr. The launcher does so before SIGKILL.
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    sigint = GracefulSigint.install()  # before init: rclpy's handler chains to the one it finds
    try:
        rclpy.init(args=args)
    except RCLError as exc:
        print(f"[{label}] cannot initialise ROS: {exc}", file=sys.stderr)
        return 1
    if sigint.received:  # came before rclpy's handler was there to shut the context down
        rclpy.try_shutdown()
        return 0
    return spin_nodes([node_cls], threads=threads)


def spin_nodes(node_classes: list[type], *, threads: int = 1) -> int:
    """Instantiate each class in the initialised context, spin them until SIGINT/SIGTERM, close and tear down.

    threads: executor threads (more than one, or more than one node: a MultiThreadedExecutor). Returns 0
    on a clean shutdown, 2 when a node's parameters are invalid, 1 on a ROS error or a node that fails to
    start (its traceback on stderr; the nodes started so far are still closed).
    """
    nodes: list = []
    code = 0
    cls = None
    try:
        for cls in node_classes:
            nodes.append(cls())
        if threads > 1 or len(nodes) > 1:
            executor = MultiThreadedExecutor(num_threads=max(threads, 2))
        else:
            executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError as exc:
        # A signal can shut the context down while spin() builds its wait set; rclpy then raises
        # RCLError("context is not valid") instead of ExternalShutdownException.
        if rclpy.ok():
            print(f"[{_label(cls)}] ROS error: {exc}", file=sys.stderr)
            code = 1
    except ConfigError as exc:
        print(f"[{_label(cls)}] invalid parameters: {exc}", file=sys.stderr)
        code = 2
    except Exception:  # a node failing to start must still let the others close cleanly
        print(f"[{_label(cls)}] failed:\n{traceback.format_exc()}", file=sys.stderr)
        code = 1
    finally:
        for node in reversed(nodes):
            close = getattr(node, "close", None)
            if callable(close):
                close()  # the node's own work (joins, a last checkpoint) is not bounded here
        # Middleware teardown can hang (rare; seen in CI inside destroy_node after a clean spin): bound
        # it, so the process ends with its stacks on stderr and the exit code of its run instead of
        # waiting for SIGKILL (teardown.py says why the deadline is native).
        with TeardownDeadline(timeout_s=TEARDOWN_TIMEOUT_S, exit_code=code):
            for node in reversed(nodes):
                node.destroy_node()
            rclpy.try_shutdown()
    return code


def _label(cls) -> str:
    return getattr(cls, "NODE_NAME", getattr(cls, "__name__", "?"))
