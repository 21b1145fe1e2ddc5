"""Full disk (issue 39): a bag written onto a 4 MiB tmpfs until ENOSPC is closed with every message
written before it, readable by rosbags (metadata.yaml, no recovery) and by the mcap reader; the
`seafuse bag record` CLI says so once and exits with EXIT_DISK_FULL while a node beside it keeps
working. Needs root (or CAP_SYS_ADMIN) to mount the tmpfs; skips with the reason otherwise.
"""

from __future__ import annotations

import errno
import sys

import numpy as np
import pytest
from mcap.reader import make_reader
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import Image
from std_msgs.msg import String

from seafuse_bags.bag_space import RESERVE_NAME
from seafuse_bags.bagio import BagDiskFullError, BagWriter, typestore
from seafuse_bags.cli_bag import EXIT_DISK_FULL
from tests.helpers import ROOT, spin_until, start_process, tmpfs
from tests.seafuse_bags.bag_consumer_node import OUTPUT_TOPIC

TOPIC = "/camera/image_raw"
IMAGE = "sensor_msgs/msg/Image"


@pytest.fixture
def small_disk(tmp_path):
    """A 4 MiB tmpfs mounted on tmp_path/disk, unmounted afterwards."""
    with tmpfs(tmp_path / "disk", 4) as mount_point:
        yield mount_point


def _image(i: int, size: int = 200_000) -> Image:
    pixels = np.random.default_rng(i).integers(0, 255, size, dtype=np.uint8)  # incompressible
    msg = Image(height=1, width=size, encoding="mono8", step=size, data=pixels.tobytes())
    msg.header.frame_id = "camera"
    msg.header.stamp.sec = i + 1
    return msg


def _image_cdr(i: int) -> bytes:
    return serialize_message(_image(i))


def _read_both(bag) -> tuple[list[bytes], list[bytes]]:
    """Message payloads as rosbags reads the bag directory and as the mcap reader reads its file."""
    with Reader(bag) as reader:
        by_rosbags = [bytes(data) for _conn, _t, data in reader.messages()]
    with (bag / f"{bag.name}.mcap").open("rb") as stream:
        mcap = make_reader(stream)
        assert mcap.get_summary() is not None  # a closed file, not a recovered one
        by_mcap = [bytes(m.data) for _s, _c, m in mcap.iter_messages(log_time_order=True)]
    return by_rosbags, by_mcap


def _write_until_full(writer: BagWriter, first: int) -> tuple[list[bytes], BagDiskFullError]:
    written = []
    for i in range(first, first + 100):
        data = _image_cdr(i)
        try:
            writer.write(TOPIC, IMAGE, i * 1_000_000, data)
        except BagDiskFullError as exc:
            return written + ([data] if exc.written else []), exc
        written.append(data)
    raise AssertionError("the 4 MiB disk never filled up")


def test_a_bag_that_fills_the_disk_is_closed_with_every_message_written(small_disk):
    bag = small_disk / "bag"
    writer = BagWriter(bag)
    writer.open()
    written, _exc = _write_until_full(writer, 0)
    with pytest.raises(BagDiskFullError):
        writer.write(TOPIC, IMAGE, 10**12, _image_cdr(999))  # and so is every later message
    writer.close()
    assert len(written) >= 12  # 200 kB each: most of the 4 MiB holds messages
    assert _read_both(bag) == (written, written)
    assert not (bag / RESERVE_NAME).exists()


def test_a_disk_filled_by_another_writer_keeps_the_chunk_that_did_not_fit(small_disk):
    bag = small_disk / "bag"
    writer = BagWriter(bag)
    writer.open()
    written = [_image_cdr(i) for i in range(5)]  # 1.0 MB: just under one chunk, all still in memory
    for i, data in enumerate(written):
        writer.write(TOPIC, IMAGE, i * 1_000_000, data)
    _fill(small_disk / "filler")  # someone else takes all the free space
    more, exc = _write_until_full(writer, 5)
    assert exc.written and "writing a chunk" in str(exc)  # the chunk write failed; the chunk is kept
    writer.close()
    assert _read_both(bag) == (written + more, written + more)
    assert len(written + more) == 6


def test_a_message_the_space_reserve_cannot_cover_is_refused_before_it_is_written(small_disk):
    _fill(small_disk / "filler", limit=3 * 2**20)  # 1 MiB left: less than a chunk and its reserve
    bag = small_disk / "bag"
    writer = BagWriter(bag)
    writer.open()
    written, exc = _write_until_full(writer, 0)
    assert not exc.written and "reserving space" in str(exc)
    writer.close()
    assert _read_both(bag) == (written, written)
    assert 2 <= len(written) < 5


def _fill(path, limit: int = 2**40) -> None:
    """Write zeros into `path` until the disk is full or `limit` bytes are written."""
    with path.open("wb", buffering=0) as filler:
        try:
            while filler.tell() < limit:
                filler.write(b"\0" * 4096)
        except OSError as exc:
            assert exc.errno == errno.ENOSPC


def test_bag_record_stops_on_a_full_disk_and_a_node_beside_it_keeps_working(small_disk, ros_node):
    node, executor = ros_node
    consumer = start_process([sys.executable, "-m", "tests.seafuse_bags.bag_consumer_node"], cwd=ROOT)
    record = [sys.executable, "-m", "seafuse_ros.cli", "bag", "record", "-o", str(small_disk / "bag"), TOPIC]
    recorder = start_process(record, cwd=ROOT)
    outputs: list[str] = []
    node.create_subscription(String, OUTPUT_TOPIC, lambda m: outputs.append(m.data), 100)
    pub = node.create_publisher(Image, TOPIC, 10)
    store = typestore()
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() >= 2, 60.0), "recorder or node not up"
        assert spin_until(executor, lambda: node.count_publishers(OUTPUT_TOPIC) >= 1, 30.0)
        sent = 0
        while recorder.poll() is None and sent < 60:
            pub.publish(_image(sent))
            sent += 1
            spin_until(executor, lambda: False, 0.1)
        recorder.wait(timeout=30)
        log = recorder.stdout.read()
        before = len(outputs)
        for i in range(sent, sent + 5):  # the node still takes inputs after the recorder ended
            pub.publish(_image(i))
            spin_until(executor, lambda: False, 0.2)
        assert spin_until(executor, lambda: len(outputs) >= before + 3, 20.0), outputs[-3:]
        assert consumer.poll() is None
    finally:
        recorder.kill()
        consumer.terminate()
        consumer.wait(timeout=30)
    assert recorder.returncode == EXIT_DISK_FULL, log
    assert log.count("disk full at") == 2, log  # the recorder's log line and the CLI's closing message
    assert "the bag is closed and holds the" in log
    by_rosbags, by_mcap = _read_both(small_disk / "bag")
    recorded = int(log.split("recorded ")[1].split()[0])
    assert len(by_rosbags) == len(by_mcap) == recorded >= 10, log
    assert [store.deserialize_cdr(d, IMAGE).header.stamp.sec for d in by_rosbags] == list(range(1, recorded + 1))
