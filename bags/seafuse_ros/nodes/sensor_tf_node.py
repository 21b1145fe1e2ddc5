"""Sensor tf node: the rig's extrinsics on /tf_static, as tf2's static_transform_publisher does.

Reads the rig's sensors.yaml (frames.<sensor>.frame_id and base_link_to_sensor) and publishes one
tf2_msgs/TFMessage on /tf_static, reliable and transient local (latched: a tf2 listener, RViz or
Foxglove that starts later still gets it), with base_frame -> frame_id for every sensor frame
(camera_optical, lidar, radar, ...), stamped 0. It is the only publisher of these transforms; the
ICP node publishes map -> odom -> base_link on /tf.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from geometry_msgs.msg import TransformStamped
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

from seafuse_common.config import require
from seafuse_common.paths import config_file
from seafuse_common.sensors import sensor_frames
from seafuse_ros.convert import make_header, matrix_to_transform
from seafuse_ros.node import SeaFuseNode, run_node

TF_STATIC_QOS = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                           durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)  # fmt: skip
"""The QoS of tf2's StaticTransformBroadcaster."""


@dataclass
class SensorTfConfig:
    """Parameters of the sensor tf node."""

    sensors_file: str = ""
    """The rig's sensors.yaml (frames.<sensor>.frame_id, base_link_to_sensor): a path or a file name in ros_ws/config; required."""
    base_frame: str = "base_link"
    """Parent frame of every sensor transform."""

    def validate(self) -> None:
        require(bool(self.sensors_file), "sensors_file is required (the rig's sensors.yaml)")
        require(bool(self.base_frame), "base_frame must not be empty")


def static_transforms(frames: dict, *, base_frame: str, stamp_ns: int) -> list[TransformStamped]:
    """{frame_id: base -> frame 4 x 4} -> one TransformStamped per frame, sorted by frame_id."""
    header = make_header(stamp_ns, base_frame)
    items = sorted((f, m) for f, m in frames.items() if f != base_frame)
    return [TransformStamped(header=header, child_frame_id=f, transform=matrix_to_transform(m)) for f, m in items]


class SensorTfNode(SeaFuseNode):
    NODE_NAME = "sensor_tf"
    CONFIG = SensorTfConfig

    def __init__(self) -> None:
        from tf2_msgs.msg import TFMessage

        super().__init__(self.NODE_NAME, config_cls=self.CONFIG)
        frames = sensor_frames(config_file(self.config.sensors_file))
        # Stamp 0: a static transform holds at every time, and a replay publishes the same message twice.
        transforms = static_transforms(frames, base_frame=self.config.base_frame, stamp_ns=0)
        self.publisher = self.create_publisher(TFMessage, "/tf_static", TF_STATIC_QOS)
        self.publish_counted(self.publisher, TFMessage(transforms=transforms))
        self.diag.set_value("frames", ",".join(t.child_frame_id for t in transforms))
        self.get_logger().info(f"/tf_static: {self.config.base_frame} -> {', '.join(sorted(frames))}")


def main(args=None) -> int:
    return run_node(SensorTfNode, args)


if __name__ == "__main__":
    sys.exit(main())
