"""A tiny SeaFuse consumer for the bag player tests: Image in, derived String out, ack per input.

Its output depends on the order and completeness of its input (a running checksum), and it sleeps
a varying time per image, so only a lockstep replay reproduces it exactly. Run it as
`python -m tests.seafuse_bags.bag_consumer_node` from the repository root.
"""

from __future__ import annotations

import json
import time
import zlib
from dataclasses import dataclass

import numpy as np
from rclpy.qos import QoSProfile, QoSReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Image
from std_msgs.msg import String

from seafuse_common.config import require
from seafuse_ros.convert import ConversionError, image_to_array, time_to_ns
from seafuse_ros.node import SeaFuseNode, run_node

OUTPUT_TOPIC = "/test_consumer/derived"
NODE_NAME = "bag_test_consumer"


@dataclass
class ConsumerConfig:
    """Config of the test consumer."""

    max_delay_s: float = 0.05
    """Largest artificial processing delay per image, seconds."""

    def validate(self) -> None:
        require(self.max_delay_s >= 0, "max_delay_s must be >= 0")


class ConsumerNode(SeaFuseNode):
    NODE_NAME = NODE_NAME

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, config_cls=ConsumerConfig, **kwargs)
        self._checksum = 0
        self._count = 0
        reliable = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.RELIABLE)
        self._pub = self.create_publisher(String, OUTPUT_TOPIC, reliable)
        self.create_subscription(Image, "/camera/image_raw", self._on_image, qos_profile_sensor_data)

    def _on_image(self, msg: Image) -> None:
        stamp = time_to_ns(msg.header.stamp)
        self.diag.received("/camera/image_raw")
        try:
            pixels = image_to_array(msg)
        except ConversionError as exc:
            self.reject("/camera/image_raw", "bad_image", str(exc), stamp_ns=stamp)
            return
        # Slow down by a content-dependent amount so a timed replay would drop messages.
        time.sleep(self.config.max_delay_s * (int(pixels.flat[0]) % 5) / 4)
        self._count += 1
        self._checksum = zlib.crc32(pixels.tobytes(), self._checksum)
        out = {"stamp": stamp, "mean": float(np.mean(pixels)), "count": self._count, "crc": self._checksum}
        self.publish_counted(self._pub, String(data=json.dumps(out, sort_keys=True)))
        self.ack("/camera/image_raw", stamp)


def main(args=None) -> int:
    return run_node(ConsumerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
