"""Read recorded bags into plain Python (no ROS runtime): decoded with the rosbags typestore."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from seafuse_bags.bagio import BagReader, typestore
from seafuse_bags.decoded import cloud_fields, image_array, stamp_ns
from seafuse_common import transforms

__all__ = ["by_stamp", "cloud_xyz", "image_array", "pose_matrix", "read_topics", "stamp_ns"]


def read_topics(bag_dir: str | Path, topics: list[str]) -> dict[str, list]:
    """{topic: [decoded messages in log order]} for the topics present in the bag."""
    store = typestore()
    out: dict[str, list] = defaultdict(list)
    with BagReader(bag_dir) as reader:
        wanted = [t for t in topics if t in reader.topics]
        for m in reader.messages(wanted):
            out[m.topic].append(store.deserialize_cdr(m.data, m.msgtype))
    return dict(out)


def by_stamp(messages: list) -> dict[int, object]:
    """{header stamp: last message with that stamp}."""
    return {stamp_ns(m): m for m in messages}


def cloud_xyz(msg) -> np.ndarray:
    """Decoded PointCloud2 -> [N x 3] float64 of its finite x, y, z."""
    if not {"x", "y", "z"} <= {f.name for f in msg.fields}:
        return np.zeros((0, 3))
    xyz = cloud_fields(msg, ("x", "y", "z")).astype(np.float64)
    return xyz[np.isfinite(xyz).all(axis=1)]


def pose_matrix(pose) -> np.ndarray:
    """Decoded geometry_msgs/Pose -> 4x4."""
    return transforms.pose_matrix(pose.position, pose.orientation)
