"""record -> play -> record over real DDS gives the same messages; play --rate 2 timing; types."""

from __future__ import annotations

import signal
import subprocess
import threading

import pytest

from seafuse_bags.bagio import BagError, BagReader, BagWriter
from seafuse_bags.ros.messages import deserialize
from seafuse_bags.ros.player import BagPlayer
from seafuse_bags.ros.recorder import BagRecorder
from tests.helpers import spin_until, start_process
from tests.seafuse_bags.bag_fixtures import CHATTER, IMAGE, INFO, write_camera_bag


def _content(bag, *, decode: bool = False) -> dict[str, list]:
    with BagReader(bag) as reader:
        out: dict[str, list] = {}
        for msg in reader.messages():
            out.setdefault(msg.topic, []).append(deserialize(msg.data, msg.msgtype) if decode else msg.data)
        return out


def _play(bag, context, **kw):
    return BagPlayer(bag, context=context, wait_for_subscribers=True, **kw).run()


def test_record_play_record_gives_same_messages(tmp_path, ros_node):
    node, _ = ros_node
    source = write_camera_bag(tmp_path / "source", frames=15, period_s=0.02)
    # First recording: the CLI recorder in its own process.
    first = tmp_path / "first"
    proc = start_process(["seafuse", "bag", "record", "-o", str(first), IMAGE, INFO, "--regex", "^/test/"])
    try:
        stats = _play(source, node.context)
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert stats.sent == 45
    # Second recording: an in-process recorder thread, player in this thread.
    second = tmp_path / "second"
    recorder = BagRecorder(second, topics=[IMAGE, INFO, CHATTER], compression=True, context=node.context)
    thread = threading.Thread(target=recorder.run)
    thread.start()
    try:
        assert recorder.wait_until_subscribed([])  # graph checked once; topics follow the player
        _play(first, node.context)
    finally:
        recorder.stop()
        thread.join(timeout=30)
    # DDS pads the CDR payload to 4 bytes, so compare decoded messages with the written bag and
    # the exact bytes between the two recordings.
    assert _content(first, decode=True) == _content(source, decode=True)
    assert _content(second) == _content(first)
    with BagReader(second) as reader:
        qos = reader.topic_info[IMAGE].qos
        assert reader.compression == "zstd"
    assert qos and qos[0].reliability.name == "BEST_EFFORT"  # offered sensor QoS carried through


def test_play_rate_2_halves_the_duration(tmp_path, ros_node):
    node, _ = ros_node
    bag = write_camera_bag(tmp_path / "bag", frames=21, period_s=0.1)  # 2.0 s of bag time
    stats = BagPlayer(bag, rate=2.0, context=node.context).run()
    assert stats.sent == 63
    assert stats.bag_span_s == pytest.approx(2.0, abs=1e-3)
    # Functional check, generous: 1.0 s expected, wall_s includes setup and a 0.1 s drain.
    assert 0.9 < stats.wall_s < 1.9, stats.wall_s


def test_topics_exclude_and_start_offset(tmp_path, ros_node):
    node, _ = ros_node
    bag = write_camera_bag(tmp_path / "bag", frames=10, period_s=0.05)
    stats = BagPlayer(bag, rate=10.0, exclude=[INFO], start_offset_s=0.2, context=node.context).run()
    assert set(stats.per_topic) == {IMAGE, CHATTER}
    assert stats.per_topic[IMAGE] == 6  # frames at 0.20, 0.25, ... 0.45 s
    with pytest.raises(BagError, match="/nope"):
        BagPlayer(bag, topics=["/nope"])


def test_loop_plays_the_bag_again_and_publishes_clock(tmp_path, ros_node):
    from rosgraph_msgs.msg import Clock

    node, executor = ros_node
    clocks: list[int] = []
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec), 100)
    bag = write_camera_bag(tmp_path / "bag", frames=3, period_s=0.01)
    player = BagPlayer(bag, rate=5.0, loop=True, max_loops=3, publish_clock=True, context=node.context)
    stats = player.run()
    assert stats.loops == 3
    assert stats.sent == 27
    with BagReader(bag) as reader:
        log_times = [m.log_time_ns for m in reader.messages()]
    spin_until(executor, lambda: len(clocks) >= 9, 5.0)
    # /clock carries the bag's log times (the subscription may have matched after the first few).
    assert clocks and set(clocks) <= set(log_times) and clocks[-1] == log_times[-1]


def test_play_names_missing_types(tmp_path, monkeypatch):
    bag = tmp_path / "bag"
    with BagWriter(bag) as writer:
        writer.write("/x", "std_msgs/msg/String", 1, b"\x00\x01\x00\x00\x02\x00\x00\x00a\x00")
    # Pretend std_msgs is not installed: the player must say which type is missing, not crash.
    import seafuse_bags.ros.player as player_mod
    from seafuse_bags.ros.messages import UnknownMessageTypeError

    def missing(name):
        raise UnknownMessageTypeError(name)

    monkeypatch.setattr(player_mod, "message_class", missing)
    with pytest.raises(BagError, match=r"std_msgs/msg/String \(topics /x\)"):
        BagPlayer(bag)
    res = subprocess.run(["seafuse", "bag", "play", str(tmp_path / "absent")], capture_output=True, text=True)
    assert res.returncode == 2 and "does not exist" in res.stderr
