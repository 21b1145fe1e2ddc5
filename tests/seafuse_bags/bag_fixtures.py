"""Small bags for the bag tooling tests, written with BagWriter (real MCAP, real CDR)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from rclpy.qos import QoSProfile, QoSReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo
from std_msgs.msg import String

from seafuse_bags.bagio import BagWriter
from seafuse_bags.ros.bag_qos import to_bag_qos
from seafuse_bags.ros.messages import serialize
from seafuse_ros.convert import array_to_image, make_header

IMAGE = "/camera/image_raw"
INFO = "/camera/camera_info"
CHATTER = "/test/chatter"
RELIABLE = QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE)


def write_camera_bag(path: Path, *, frames: int = 12, period_s: float = 0.05, seed: int = 0, **writer_kw) -> Path:
    """Images (mono8 24 x 32, sensor QoS), camera infos and strings (reliable) every period_s.

    Stamps are a minute in the past (nodes reject stamps far in the future); log time = stamp.
    """
    rng = np.random.default_rng(seed)
    t0 = (time.time_ns() // 1_000_000_000 - 60) * 1_000_000_000
    with BagWriter(path, **writer_kw) as bag:
        bag.add_topic(IMAGE, "sensor_msgs/msg/Image", qos=[to_bag_qos(qos_profile_sensor_data)])
        bag.add_topic(INFO, "sensor_msgs/msg/CameraInfo", qos=[to_bag_qos(qos_profile_sensor_data)])
        bag.add_topic(CHATTER, "std_msgs/msg/String", qos=[to_bag_qos(RELIABLE)])
        for i in range(frames):
            stamp = t0 + int(i * period_s * 1e9)
            header = make_header(stamp, "camera_optical")
            pixels = rng.integers(0, 255, size=(24, 32), dtype=np.uint8)
            bag.write(
                IMAGE,
                "sensor_msgs/msg/Image",
                stamp,
                serialize(array_to_image(pixels, encoding="mono8", header=header)),
            )
            bag.write(
                INFO,
                "sensor_msgs/msg/CameraInfo",
                stamp + 1000,
                serialize(CameraInfo(header=header, width=32, height=24)),
            )
            bag.write(CHATTER, "std_msgs/msg/String", stamp + 2000, serialize(String(data=f"msg {i}")))
    return path
