"""Bags written by BagWriter open in the `mcap` library and decode with mcap-ros2-support,
custom seafuse_msgs types included; zstd chunks and split bags read back."""

from __future__ import annotations

import json
import subprocess

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from seafuse_bags.bag_info import bag_summary
from seafuse_bags.bagio import BagReader, BagWriter, header_stamp_ns
from seafuse_bags.ros.messages import serialize
from seafuse_msgs.msg import BevBox, BevBoxArray, ProcessedAck
from seafuse_ros.convert import make_header

BOXES, ACK = "seafuse_msgs/msg/BevBoxArray", "seafuse_msgs/msg/ProcessedAck"


def _boxes(i: int) -> BevBoxArray:
    box = BevBox(yaw=0.5 * i, class_id=3, label="boat", score=0.75)
    box.center.x = float(i)
    return BevBoxArray(header=make_header(5_000_000_000 + i, "base_link"), boxes=[box, box])


def _write(path, **kw):
    with BagWriter(path, **kw) as bag:
        for i in range(20):
            bag.write("/gt/boxes", BOXES, 10**9 + i * 10**8, serialize(_boxes(i)))
            ack = ProcessedAck(header=make_header(i, ""), node="/n", topic="/t", accepted=bool(i % 2))
            bag.write("/seafuse/ack", ACK, 10**9 + i * 10**8 + 1, serialize(ack))
    return path


@pytest.mark.parametrize("compression", [False, True])
def test_custom_types_decode_in_mcap_library(tmp_path, compression):
    bag = _write(tmp_path / "bag", compression=compression)
    with (bag / "bag.mcap").open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        decoded = [(ch.topic, sch.name, msg) for sch, ch, _raw, msg in reader.iter_decoded_messages()]
        summary = reader.get_summary()
    assert len(decoded) == 40
    assert {c.compression for c in summary.chunk_indexes} == {"zstd" if compression else ""}
    boxes = [m for topic, _, m in decoded if topic == "/gt/boxes"]
    assert boxes[7].boxes[1].label == "boat" and boxes[7].boxes[0].center.x == 7.0
    assert boxes[7].header.stamp.nanosec == 7
    acks = [m for topic, _, m in decoded if topic == "/seafuse/ack"]
    assert [a.accepted for a in acks[:3]] == [False, True, False]
    assert {name for _, name, _ in decoded} == {BOXES, ACK}


def test_split_bag_by_size_and_duration(tmp_path):
    by_size = _write(tmp_path / "size", max_size_bytes=1500)
    by_time = _write(tmp_path / "time", max_duration_ns=500_000_000)
    for bag in (by_size, by_time):
        files = sorted(p.name for p in bag.glob("*.mcap"))
        assert len(files) >= 3, files
        with BagReader(bag) as reader:
            msgs = list(reader.messages())
            assert reader.message_count == 40 and reader.topic_info["/gt/boxes"].count == 20
        assert [m.log_time_ns for m in msgs] == sorted(m.log_time_ns for m in msgs)
        assert [header_stamp_ns(m.msgtype, m.data) for m in msgs if m.topic == "/gt/boxes"][:2] == [
            5_000_000_000,
            5_000_000_001,
        ]
    assert len(list(by_time.glob("*.mcap"))) == 4  # 2 s of log time in 0.5 s parts


def test_info_summary_and_json(tmp_path):
    bag = _write(tmp_path / "bag", compression=True)
    summary = bag_summary(bag)
    assert summary["message_count"] == 40 and summary["compression"] == "zstd"
    boxes = summary["topics"]["/gt/boxes"]
    assert boxes["type"] == BOXES and boxes["count"] == 20
    assert boxes["rate_hz"] == pytest.approx(10.0, rel=1e-3)
    assert boxes["bytes"] == 20 * len(serialize(_boxes(0)))
    assert summary["duration_s"] == pytest.approx(1.9, abs=1e-3)
    res = subprocess.run(["seafuse", "bag", "info", "--json", str(bag)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["topics"]["/seafuse/ack"]["count"] == 20
    table = subprocess.run(["seafuse", "bag", "info", str(bag)], capture_output=True, text=True).stdout
    assert "/gt/boxes" in table and "seafuse_msgs/msg/BevBoxArray" in table
