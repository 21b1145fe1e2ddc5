"""Arrays from messages decoded by the rosbags typestore (bag readers, reports, benchmarks).

The ROS-runtime converters in `seafuse_ros.convert` work on rclpy messages; these serve
code that reads bags without a ROS runtime.
"""

from __future__ import annotations

import numpy as np


def stamp_ns(msg) -> int:
    """Header stamp of a decoded message in ns (0 without a header)."""
    header = getattr(msg, "header", None)
    if header is None:
        return 0
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def cloud_fields(msg, names: tuple[str, ...]) -> np.ndarray:
    """Decoded PointCloud2 -> [N x len(names)] float32 of the named float32 fields (KeyError if absent)."""
    offsets = {f.name: f.offset for f in msg.fields}
    n = msg.width * msg.height
    if n == 0:
        return np.zeros((0, len(names)), np.float32)
    raw = np.frombuffer(bytes(msg.data), np.uint8).reshape(n, msg.point_step)
    return np.stack([raw[:, offsets[c] : offsets[c] + 4].copy().view("<f4")[:, 0] for c in names], axis=1)


def image_array(msg) -> np.ndarray:
    """Decoded sensor_msgs/Image -> [H x W x 3] (rgb8 / bgr8 as RGB, alpha dropped) or [H x W]
    (mono8 / mono16 / 16UC1 / 32FC1), honouring row padding (step). A writable copy: the message
    buffer is read-only and torch refuses to wrap such arrays."""
    dtype = {"mono16": np.uint16, "16UC1": np.uint16, "32FC1": np.float32}.get(msg.encoding, np.uint8)
    channels = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4}.get(msg.encoding, 1)
    row = msg.width * channels * np.dtype(dtype).itemsize
    raw = np.asarray(msg.data, dtype=np.uint8).reshape(msg.height, msg.step)[:, :row]
    arr = np.array(raw).view(dtype).reshape(msg.height, msg.width, channels)
    if msg.encoding in ("bgr8", "bgra8"):
        arr = arr[:, :, 2::-1] if channels == 4 else arr[:, :, ::-1]
    return arr[:, :, 0] if channels == 1 else np.ascontiguousarray(arr[:, :, :3])
