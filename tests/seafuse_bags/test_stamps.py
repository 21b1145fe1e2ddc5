"""StampGuard rules, and the guard as every SeaFuseNode applies it to its subscriptions."""

import pytest
from sensor_msgs.msg import Image

from seafuse_bags.ros.convert import ns_to_time
from seafuse_bags.stamps import NS, StampGuard, StampVerdict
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

    from seafuse_bags.ros.node import SeaFuseNode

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
