"""Read a SeaFuse rosbag2 directory (docs/topics.md) into reconstruction Frames.

Camera images become RGB frames posed by /gt/camera/pose (or /camera/pose); LiDAR points are
projected into the camera as sparse depth through the static extrinsics of sensors.yaml; the
pinhole ambient view (tidal_flat) becomes ambient frames; /gt/depth gives held-out depth.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml

from seafuse_bags.bagio import BagReader
from seafuse_bags.ros.messages import deserialize
from seafuse_common.sensors import lidar_beams
from seafuse_recon.data import DatasetError, Frame
from seafuse_recon.geometry import lidar_in_camera
from seafuse_ros.convert import (
    ConversionError,
    camera_info_to_intrinsics,
    image_to_array,
    pointcloud2_to_array,
    pose_to_matrix,
    time_to_ns,
    to_rgb,
    xyz_array,
)

TOPICS = (
    "/camera/image_raw",
    "/camera/camera_info",
    "/camera/pose",
    "/gt/camera/pose",
    "/gt/depth",
    "/lidar/points",
    "/lidar/ambient",
    "/lidar/ambient/camera_info",
)


def read_sensors(bag_dir: Path) -> dict:
    path = Path(bag_dir) / "sensors.yaml"
    if not path.is_file():
        return {}
    return yaml.safe_load(path.read_text()) or {}


def extrinsic(sensors: dict, name: str) -> np.ndarray | None:
    """base_link -> sensor 4x4 from sensors.yaml, or None."""
    entry = sensors.get("frames", {}).get(name)
    return None if entry is None else np.asarray(entry["base_link_to_sensor"], dtype=np.float64)


def _group(bag_dir: Path) -> dict[int, dict[str, object]]:
    by_stamp: dict[int, dict[str, object]] = defaultdict(dict)
    with BagReader(bag_dir) as reader:
        for m in reader.messages([t for t in TOPICS if t in reader.topics]):
            msg = deserialize(m.data, m.msgtype)
            stamp = time_to_ns(msg.header.stamp) if hasattr(msg, "header") else m.log_time_ns
            by_stamp[stamp][m.topic] = msg
    return by_stamp


def load_bag(bag_dir: str | Path, *, pose_topic: str | None = None, lidar: bool = True, ambient: bool = True,
             holdout_every: int = 8) -> tuple[list[Frame], list[Frame]]:  # fmt: skip
    """(train, test) frames of a bag; every `holdout_every`-th camera frame is held out."""
    bag_dir = Path(bag_dir)
    sensors = read_sensors(bag_dir)
    t_base_cam, t_base_lidar = extrinsic(sensors, "camera"), extrinsic(sensors, "lidar")
    t_base_amb = extrinsic(sensors, "ambient")
    beams = lidar_beams(bag_dir / "sensors.yaml") if sensors else None
    groups = _group(bag_dir)
    if pose_topic is None:
        pose_topic = "/gt/camera/pose" if any("/gt/camera/pose" in g for g in groups.values()) else "/camera/pose"
    train: list[Frame] = []
    test: list[Frame] = []
    ambient_frames: list[Frame] = []
    amb_scale = None
    n = 0
    for stamp in sorted(groups):
        g = groups[stamp]
        if not {"/camera/image_raw", "/camera/camera_info", pose_topic} <= set(g):
            continue
        try:
            intr = camera_info_to_intrinsics(g["/camera/camera_info"])
            img = g["/camera/image_raw"]
            rgb = np.ascontiguousarray(to_rgb(image_to_array(img), img.encoding))
            c2w = pose_to_matrix(g[pose_topic].pose)
        except ConversionError:
            continue
        gt = pose_to_matrix(g["/gt/camera/pose"].pose) if "/gt/camera/pose" in g else None
        k = np.array([intr.fx, intr.fy, intr.cx, intr.cy])
        held = holdout_every > 0 and n % holdout_every == holdout_every // 2
        n += 1
        depth, free_range = None, None
        if held and "/gt/depth" in g:
            depth = image_to_array(g["/gt/depth"]).astype(np.float32)
        elif lidar and "/lidar/points" in g and t_base_cam is not None and t_base_lidar is not None:
            pts = xyz_array(pointcloud2_to_array(g["/lidar/points"]))
            t_cam_lidar = np.linalg.inv(t_base_cam) @ t_base_lidar
            depth, free_range = lidar_in_camera(pts, t_cam_lidar, k, intr.width, intr.height, c2w=c2w, beams=beams)
        frame = Frame(image=rgb, intrinsics=k, c2w=c2w, depth=depth, free_range=free_range, gt_c2w=gt, stamp_ns=stamp)
        (test if held else train).append(frame)
        if (
            ambient
            and not held
            and "/lidar/ambient" in g
            and "/lidar/ambient/camera_info" in g
            and t_base_amb is not None
        ):
            a_intr = camera_info_to_intrinsics(g["/lidar/ambient/camera_info"])
            raw = image_to_array(g["/lidar/ambient"]).astype(np.float32)
            amb_scale = amb_scale or float(np.percentile(raw, 99.5)) or 1.0
            a_c2w = c2w @ np.linalg.inv(t_base_cam) @ t_base_amb
            a_k = np.array([a_intr.fx, a_intr.fy, a_intr.cx, a_intr.cy])
            ambient_frames.append(
                Frame(image=np.clip(raw / amb_scale, 0, 1), intrinsics=a_k, c2w=a_c2w, stamp_ns=stamp)
            )
    if not train:
        raise DatasetError(f"{bag_dir}: no camera frame with image, camera_info and {pose_topic}")
    return train + ambient_frames, test
