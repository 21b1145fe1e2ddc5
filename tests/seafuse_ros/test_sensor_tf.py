"""The rig's extrinsics from sensors.yaml and the sensor tf node that latches them on /tf_static."""

from __future__ import annotations

import signal

import numpy as np
import pytest
import yaml
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

from seafuse_common.config import ConfigError
from seafuse_common.paths import config_file
from seafuse_common.sensors import sensor_frames
from seafuse_ros.convert import transform_to_matrix
from tests.helpers import ROOT, spin_until, start_process

HARBOR = ROOT / "bags" / "data" / "harbor" / "sensors.yaml"


def test_one_transform_per_sensor_frame():
    frames = sensor_frames(HARBOR)
    assert sorted(frames) == ["camera_optical", "lidar", "radar"]  # the ambient view shares frame lidar
    doc = yaml.safe_load(HARBOR.read_text())["frames"]
    np.testing.assert_allclose(frames["lidar"], doc["lidar"]["base_link_to_sensor"])
    np.testing.assert_allclose(frames["camera_optical"], doc["camera"]["base_link_to_sensor"])
    assert config_file("sensors_usv.yaml") == ROOT / "ros_ws" / "config" / "sensors_usv.yaml"
    assert sorted(sensor_frames(config_file("sensors_usv.yaml"))) == ["camera_optical", "lidar", "radar"]


def test_bad_sensor_descriptions_are_config_errors(tmp_path):
    (tmp_path / "no_frame.yaml").write_text(
        "frames: {radar: {base_link_to_sensor: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}}\n"
    )
    with pytest.raises(ConfigError, match="frames.radar has no frame_id"):
        sensor_frames(tmp_path / "no_frame.yaml")
    (tmp_path / "scaled.yaml").write_text(
        "frames: {radar: {frame_id: radar, base_link_to_sensor: [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}}\n"
    )
    with pytest.raises(ConfigError, match="not a rigid transform"):
        sensor_frames(tmp_path / "scaled.yaml")
    with pytest.raises(ConfigError, match="no frames mapping"):
        sensor_frames(tmp_path / "missing.yaml")


def test_node_latches_the_extrinsics_on_tf_static(ros_node):
    from tf2_msgs.msg import TFMessage

    node, executor = ros_node
    proc = start_process(["sensor_tf_node", "--ros-args", "-p", f"sensors_file:={HARBOR}"])
    try:
        # Subscribe only once the node published: transient local delivers it all the same.
        assert spin_until(executor, lambda: node.count_publishers("/tf_static") == 1, 60.0)
        received = []
        qos = QoSProfile(
            depth=1, reliability=QoSReliabilityPolicy.RELIABLE, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL
        )
        node.create_subscription(TFMessage, "/tf_static", received.append, qos)
        assert spin_until(executor, lambda: bool(received), 20.0)
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    transforms = {t.child_frame_id: t for t in received[0].transforms}
    assert sorted(transforms) == ["camera_optical", "lidar", "radar"]
    for frame, mat in sensor_frames(HARBOR).items():
        assert transforms[frame].header.frame_id == "base_link"
        np.testing.assert_allclose(transform_to_matrix(transforms[frame].transform), mat, atol=1e-9)


def test_node_without_a_sensor_description_exits_2():
    proc = start_process(["sensor_tf_node"])
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "sensors_file is required" in out, out
