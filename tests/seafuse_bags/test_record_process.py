"""RecorderProcess: `seafuse bag record` as a child process for the replay harness (real DDS, real bag)."""

from __future__ import annotations

import numpy as np
import pytest
from sensor_msgs.msg import Image
from std_msgs.msg import String

from seafuse_bags.bagio import BagReader, typestore
from seafuse_bags.ros.record_process import RecorderError, RecorderProcess
from tests.helpers import spin_until

BIG = "/rec_test/big"  # 300 kB: above the 208 KiB default socket buffer the harness's own participant has
SMALL = "/rec_test/small"


def _image(i: int) -> Image:
    msg = Image(height=300, width=1000, encoding="mono8", step=1000)
    msg.data = np.full(300_000, i % 256, dtype=np.uint8).tobytes()
    msg.header.frame_id = f"frame{i}"
    return msg


def test_records_every_message_of_a_large_topic_and_counts_them(tmp_path, ros_node):
    node, executor = ros_node
    big = node.create_publisher(Image, BIG, 10)
    small = node.create_publisher(String, SMALL, 10)
    bag = tmp_path / "out"
    with RecorderProcess(bag, regex=r"^/rec_test/", node_name="rec_test_recorder", log_dir=tmp_path) as rec:
        assert rec.wait_until_recording([BIG, SMALL], timeout_s=60.0), rec.log
        spin_until(executor, lambda: big.get_subscription_count() and small.get_subscription_count(), 30.0)
        for i in range(20):
            big.publish(_image(i))
            small.publish(String(data=f"m{i}"))
            executor.spin_once(timeout_sec=0.02)
        spin_until(executor, lambda: False, 2.0)  # let reliable repairs finish before SIGINT
    assert rec.per_topic == {BIG: 20, SMALL: 20}, rec.log
    assert "recording /rec_test/big" in (tmp_path / "recorder.log").read_text()
    store = typestore()
    with BagReader(bag) as reader:
        frames = [store.deserialize_cdr(m.data, m.msgtype).header.frame_id for m in reader.messages([BIG])]
    assert frames == [f"frame{i}" for i in range(20)]


def test_a_recorder_that_cannot_start_raises_with_its_output(tmp_path):
    rec = RecorderProcess("/proc/seafuse_not_writable", regex="^/x$")
    rec.start()
    assert not rec.wait_until_recording(["/x"], timeout_s=60.0)  # it ended: no waiting out the timeout
    with pytest.raises(RecorderError, match=r"exited with 2:\n.*seafuse bag record: .*seafuse_not_writable"):
        rec.stop()
