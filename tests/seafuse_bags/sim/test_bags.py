"""`seafuse sim` writes readable bags with every topic; shipped bags decode in the mcap library."""

from __future__ import annotations

import subprocess
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml

from seafuse_bags.bagio import BagReader
from seafuse_bags.ros.messages import deserialize
from seafuse_ros.convert import camera_info_to_intrinsics, image_to_array, pointcloud2_to_array
from tests.helpers import PYTHON, ROOT

SHIPPED = ROOT / "bags" / "data"
COMMON = {
    "/camera/image_raw",
    "/camera/camera_info",
    "/camera/pose",
    "/nav/odom",
    "/gt/odom",
    "/gt/camera/pose",
    "/gt/depth",
}
TOPICS = {
    "harbor": COMMON | {"/lidar/points", "/lidar/ambient", "/radar/points", "/gt/boxes"},
    "tidal_flat": COMMON | {"/lidar/points", "/lidar/ambient", "/lidar/ambient/camera_info", "/gt/homography"},
    "underwater": COMMON | {"/gt/boxes"},
}


def _sim(scene: str, out: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [PYTHON, "-m", "seafuse_ros.cli", "sim", scene, "--out", str(out), "--seconds", "1", "--rate", "2"]
    return subprocess.run(
        [*cmd, "--seed", "4", "--preset", "shipped", *extra], capture_output=True, text=True, timeout=120
    )


@pytest.mark.parametrize("scene", ["harbor", "tidal_flat"])
def test_seafuse_sim_writes_a_bag_with_all_topics(tmp_path, scene):
    out = tmp_path / scene
    proc = _sim(scene, out, "--set", "camera.width=80", "--set", "camera.height=60")
    assert proc.returncode == 0, proc.stderr
    assert (out / "metadata.yaml").is_file() and (out / "scene_mesh.ply").stat().st_size > 1000
    sensors = yaml.safe_load((out / "sensors.yaml").read_text())
    assert sensors["seed"] == 4 and sensors["scene"] == scene
    assert np.asarray(sensors["frames"]["camera"]["base_link_to_sensor"]).shape == (4, 4)
    with BagReader(out) as bag:
        assert set(bag.topics) == TOPICS[scene]
        counts = Counter()
        for m in bag.messages():
            msg = deserialize(m.data, m.msgtype)
            counts[m.topic] += 1
            assert m.log_time_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            if m.topic == "/camera/image_raw":
                assert image_to_array(msg).shape == (60, 80, 3) and msg.header.frame_id == "camera_optical"
            elif m.topic == "/camera/camera_info":
                assert camera_info_to_intrinsics(msg).width == 80
            elif m.topic == "/gt/depth":
                assert msg.encoding == "32FC1" and image_to_array(msg).max() > 0
            elif m.topic == "/lidar/points":
                assert pointcloud2_to_array(msg).dtype.names == ("x", "y", "z", "intensity", "ring", "t")
            elif m.topic == "/radar/points":
                assert pointcloud2_to_array(msg).dtype.names == ("x", "y", "z", "doppler", "rcs")
            elif m.topic == "/gt/boxes":
                assert msg.header.frame_id == "base_link" and {b.label for b in msg.boxes} <= {"boat", "buoy", "debris"}
            elif m.topic == "/gt/homography":
                assert msg.frame_id_1 == "lidar" and abs(msg.h[8] - 1.0) < 1e-9
            elif m.topic in ("/nav/odom", "/gt/odom"):
                assert msg.header.frame_id == "map" and msg.child_frame_id == "base_link"
        assert set(counts.values()) == {2}


def test_seafuse_sim_rejects_bad_override(tmp_path):
    proc = _sim("harbor", tmp_path / "bad", "--set", "camera.width=-1")
    assert proc.returncode == 2 and "camera width" in proc.stderr
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("scene", sorted(TOPICS))
def test_shipped_bag_decodes_in_mcap_library(scene):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    files = sorted((SHIPPED / scene).glob("*.mcap"))
    assert len(files) == 1 and files[0].stat().st_size < 8e6
    assert (SHIPPED / scene / "scene_mesh.ply").is_file() and (SHIPPED / scene / "sensors.yaml").is_file()
    counts = Counter()
    with files[0].open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            if channel.topic == "/gt/boxes":
                assert all(b.label for b in decoded.boxes)
            elif channel.topic == "/gt/homography":
                assert len(decoded.h) == 9 and decoded.status == 0
    assert set(counts) == TOPICS[scene]
    assert len(set(counts.values())) == 1 and min(counts.values()) >= 20


def test_same_seed_writes_identical_messages(tmp_path):
    from seafuse_bags.ros.sim_writer import write_scene_bag
    from tests.seafuse_bags.sim.conftest import small_scene

    # Compare decoded messages: rclpy's CDR serialiser leaves alignment padding bytes uninitialised,
    # so equal messages may differ in a few padding bytes.
    def messages(path, seed=9):
        write_scene_bag(small_scene("harbor", seed=seed), path, seconds=1.0, rate_hz=2.0)
        with BagReader(path) as bag:
            return [(m.topic, m.log_time_ns, deserialize(m.data, m.msgtype)) for m in bag.messages()]

    first, second = messages(tmp_path / "a"), messages(tmp_path / "b")
    assert len(first) == 22 and first == second
    assert messages(tmp_path / "c", seed=10) != first
