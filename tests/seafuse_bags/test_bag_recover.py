"""Damaged bags: truncated / corrupt files give a clear BagError; recover=True reads what is intact."""

from __future__ import annotations

import signal
import subprocess
import time

import pytest
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from std_msgs.msg import String

from seafuse_bags.bagio import BagError, BagReader, BagWriter
from seafuse_bags.ros.messages import deserialize, serialize
from tests.helpers import start_process

STRING = "std_msgs/msg/String"


def _write_strings(path, count: int, size: int, **kw):
    with BagWriter(path, **kw) as bag:
        for i in range(count):
            bag.write("/s", STRING, 1_000_000_000 + i, serialize(String(data=f"{i:06d}" + "x" * size)))
    return path


def test_truncated_bag_names_file_and_readable_part(tmp_path):
    # 60 x 50 kB = 3 MB: rosbags closes a chunk every 1 MiB, so there are ~3 chunks.
    bag = _write_strings(tmp_path / "bag", 60, 50_000)
    mcap = bag / "bag.mcap"
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.6)])
    with pytest.raises(BagError) as err:
        BagReader(bag)
    text = str(err.value)
    assert "bag.mcap" in text and "messages readable" in text and "recover=True" in text
    with BagReader(bag, recover=True) as reader:
        msgs = list(reader.messages())
        assert reader.recovered and any("truncated" in p for p in reader.problems)
    assert 10 <= len(msgs) < 60
    # What is recovered is intact, in order, and decodes.
    assert [deserialize(m.data, STRING).data[:6] for m in msgs] == [f"{i:06d}" for i in range(len(msgs))]


def test_corrupt_compressed_chunk(tmp_path):
    bag = _write_strings(tmp_path / "bag", 60, 50_000, compression=True)
    mcap = bag / "bag.mcap"
    data = bytearray(mcap.read_bytes())
    # Overwrite the middle of the first chunk's zstd frame: it no longer decompresses.
    start = data.find(b"zstd") + 40
    data[start : start + 64] = bytes(64)
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagError, match=r"damaged data in .*bag.*after 0 readable messages"):
        list(BagReader(bag).messages())
    with BagReader(bag, recover=True) as reader:
        assert list(reader.messages()) == []
        assert reader.problems


def test_not_a_bag(tmp_path):
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk.mcap").write_bytes(b"hello, not an mcap file")
    with pytest.raises(BagError, match="junk.mcap"):
        BagReader(tmp_path / "junk")
    with pytest.raises(BagError, match="does not exist"):
        BagReader(tmp_path / "missing")
    res = subprocess.run(["seafuse", "bag", "info", str(tmp_path / "junk")], capture_output=True, text=True)
    assert res.returncode == 2 and "junk.mcap" in res.stderr


def test_recorder_killed_with_sigkill_leaves_readable_chunks(tmp_path, ros_node):
    node, executor = ros_node
    bag = tmp_path / "killed"
    proc = start_process(["seafuse", "bag", "record", "-o", str(bag), "/big"])
    qos = QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(String, "/big", qos)
    mcap = bag / "killed.mcap"
    try:
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        time.sleep(0.3)
        # 3 MB in 100 kB messages: at least two 1 MiB chunks are complete when we kill.
        for i in range(30):
            pub.publish(String(data=f"{i:06d}" + "y" * 100_000))
            executor.spin_once(timeout_sec=0.01)
        while (not mcap.exists() or mcap.stat().st_size < 2_000_000) and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(BagError, match="killed.mcap"):
        BagReader(bag)
    with BagReader(bag, recover=True) as reader:
        msgs = list(reader.messages())
    assert len(msgs) >= 10
    assert [deserialize(m.data, STRING).data[:6] for m in msgs] == [f"{i:06d}" for i in range(len(msgs))]
    res = subprocess.run(["seafuse", "bag", "info", "--recover", str(bag)], capture_output=True, text=True)
    assert res.returncode == 0 and "RECOVERED" in res.stdout, res.stderr
