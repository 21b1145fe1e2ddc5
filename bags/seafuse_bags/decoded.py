"""Arrays from messages decoded by the rosbags typestore (bag readers, reports, benchmarks).

The ROS-runtime converters in `seafuse_bags.ros.convert` work on rclpy messages; these serve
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
