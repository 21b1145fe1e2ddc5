"""StampGuard rules, the guard as every SeaFuseNode applies it to its subscriptions, and the stamp
association every node uses (StampedBuffer lookups, StampPairer pairs)."""

from dataclasses import dataclass

import pytest
from sensor_msgs.msg import Image

from seafuse_common.stamps import NS, StampedBuffer, StampGuard, StampPairer, StampVerdict
from seafuse_ros.convert import ns_to_time
from tests.helpers import spin_until


def test_guard_rules():
    g = StampGuard(time_jump_reset_s=1.0, max_future_s=10.0)
    now = 100 * NS
    assert g.check(50 * NS, now) is StampVerdict.OK
    assert g.check(50 * NS, now) is StampVerdict.DUPLICATE
    assert g.check(49 * NS + NS // 2, now) is StampVerdict.BACKWARDS
    assert g.check(51 * NS, now) is StampVerdict.OK
    assert g.check(200 * NS, now) is StampVerdict.FUTURE
    assert g.check(10 * NS, now) is StampVerdict.RESET  # looped replay
    assert g.last_ns == 10 * NS
    assert g.check(11 * NS, 0) is StampVerdict.OK  # unknown clock: no future check


@pytest.fixture
def guarded_node():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from seafuse_ros.node import SeaFuseNode

    class Probe(SeaFuseNode):
        def __init__(self, context):
            super().__init__("stamp_probe", context=context)
            self.seen, self.jumps = [], []
            self.create_subscription(Image, "/probe/image", self.on_image, 10)

        def on_image(self, msg):
            if msg.width == 13:
                raise RuntimeError("boom")
            self.seen.append(msg.header.stamp.sec)

        def on_time_jump(self, topic, stamp_ns):
            self.jumps.append((topic, stamp_ns))

    context = rclpy.Context()
    rclpy.init(context=context)
    node = Probe(context)
    sender = rclpy.create_node("stamp_sender", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(sender)
    yield node, sender, executor
    executor.shutdown()
    node.destroy_node()
    sender.destroy_node()
    rclpy.try_shutdown(context=context)


def test_node_rejects_bad_stamps_and_frames_resets_on_loop_and_survives_exceptions(guarded_node):
    node, sender, executor = guarded_node
    pub = sender.create_publisher(Image, "/probe/image", 10)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 10.0)
    sends = [(100, 1, "cam"), (100, 1, "cam"), (99.5, 1, "cam"), (101, 13, "cam"), (101.5, 1, "bogus")]
    sends += [(102, 1, "cam"), (50, 1, "cam"), (51, 1, "")]
    for sec, width, frame in sends:
        msg = Image(width=width)
        msg.header.stamp = ns_to_time(int(sec * NS))
        msg.header.frame_id = frame
        pub.publish(msg)
    assert spin_until(executor, lambda: len(node.seen) >= 4 and node.diag.total_rejected() >= 4, 10.0)
    assert node.seen == [100, 102, 50, 51]
    assert node.jumps == [("/probe/image", 50 * NS)]
    rejected = node.diag.inputs["/probe/image"].rejected
    assert rejected == {"duplicate_stamp": 1, "stamp_backwards": 1, "internal_error": 1, "unexpected_frame_id": 1}


def test_stamped_buffer_nearest_within_tolerance():
    buf = StampedBuffer(capacity=3)
    assert buf.nearest(5 * NS, 0.2) is None
    for k in range(4):  # the first one falls out of the buffer
        buf.add(k * NS, f"item{k}")
    assert len(buf) == 3
    assert buf.nearest(2 * NS + 100_000_000, 0.2) == "item2"
    assert buf.nearest(int(2.5 * NS), 0.5) == "item2"  # a tie goes to the earlier-added item
    assert buf.nearest(int(2.5 * NS), 0.4) is None  # 0.5 s from either
    assert buf.nearest(0, 0.2) is None  # dropped, and 1 s from the oldest kept
    buf.clear()
    assert len(buf) == 0 and buf.nearest(NS, 10.0) is None


@dataclass
class Item:
    stamp_ns: int
    name: str


def test_stamp_pairer_pairs_nearest_and_drops_what_can_no_longer_pair():
    pairer = StampPairer(tolerance_s=0.05, queue=2, stale_s=1.0)
    assert pairer.push(0, Item(1 * NS, "cam1")) == (None, [])
    pair, dropped = pairer.push(1, Item(1 * NS + 30_000_000, "amb1"))  # 30 ms apart: a pair
    assert [p.name for p in pair] == ["cam1", "amb1"] and dropped == []
    # Stream 1 ahead: the newer image pairs and the older waiting ones of stream 1 go.
    pairer.push(1, Item(2 * NS, "amb2"))
    pairer.push(1, Item(3 * NS, "amb3"))
    pair, dropped = pairer.push(0, Item(3 * NS - 10_000_000, "cam3"))
    assert [p.name for p in pair] == ["cam3", "amb3"] and [d.name for d in dropped] == ["amb2"]
    # Unpaired items wait, at most `queue` per stream; stale ones (1 s behind the newest) go.
    for k, t in enumerate((4.0, 4.2, 4.4)):
        _, dropped = pairer.push(0, Item(int(t * NS), f"c{k}"))
    assert [d.name for d in dropped] == ["c0"] and [i.name for i in pairer.waiting(0)] == ["c1", "c2"]
    _, dropped = pairer.push(1, Item(int(5.3 * NS), "late"))
    assert [d.name for d in dropped] == ["c1"] and [i.name for i in pairer.take(0)] == ["c2"]
    assert pairer.waiting(0) == [] and [i.name for i in pairer.waiting(1)] == ["late"]
    pairer.reset()
    assert pairer.waiting(1) == [] and pairer.newest_ns == 0
