"""Frames from a bag (camera image, radar points, ground-truth boxes) for `seafuse detect eval`.

Pure data reading via rosbags (no rclpy): messages are decoded with the bag's own typestore.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from seafuse_bags.bagio import BagReader, typestore
from seafuse_bags.decoded import cloud_fields, image_array, stamp_ns
from seafuse_fusion.detector.config import CLASSES
from seafuse_fusion.detector.types import Boxes

TOPICS = ("/camera/image_raw", "/radar/points", "/gt/boxes")


def _radar(msg) -> np.ndarray:
    return cloud_fields(msg, ("x", "y", "z", "doppler", "rcs"))


def boxes_from_msg(msg, classes: tuple[str, ...] = CLASSES) -> Boxes:
    """Decoded BevBoxArray -> Boxes (labels mapped onto the detector's class list)."""
    keep = [b for b in msg.boxes if b.label in classes]
    if not keep:
        return Boxes()
    return Boxes(
        centers=np.array([[b.center.x, b.center.y, b.center.z] for b in keep], np.float32),
        sizes=np.array([[b.size.x, b.size.y, b.size.z] for b in keep], np.float32),
        yaw=np.array([b.yaw for b in keep], np.float32),
        class_id=np.array([classes.index(b.label) for b in keep], np.int64),
        score=np.array([b.score if b.score > 0 else 1.0 for b in keep], np.float32),
        velocity=np.array([[b.velocity.x, b.velocity.y, b.velocity.z] for b in keep], np.float32),
    )


def read_bag_frames(path: str | Path, *, max_dt_s: float = 0.05) -> list[dict]:
    """[{'stamp_ns', 'rgb', 'radar' [N x 5] or None, 'gt' Boxes}] for every image with ground truth."""
    store = typestore()
    images, radars, gts = {}, {}, {}
    with BagReader(path) as reader:
        for m in reader.messages(TOPICS):
            msg = store.deserialize_cdr(m.data, m.msgtype)
            target = {"/camera/image_raw": images, "/radar/points": radars, "/gt/boxes": gts}[m.topic]
            target[stamp_ns(msg)] = msg
    r_stamps = np.array(sorted(radars), np.int64)
    g_stamps = np.array(sorted(gts), np.int64)
    frames = []
    for stamp in sorted(images):
        gt = _nearest(g_stamps, stamp, max_dt_s)
        if gt is None:
            continue
        rs = _nearest(r_stamps, stamp, max_dt_s)
        frames.append({"stamp_ns": stamp, "rgb": image_array(images[stamp]), "radar": None if rs is None else _radar(radars[rs]),
                       "gt": boxes_from_msg(gts[gt])})  # fmt: skip
    return frames


def _nearest(stamps: np.ndarray, stamp: int, max_dt_s: float) -> int | None:
    if not len(stamps):
        return None
    i = int(np.argmin(np.abs(stamps - stamp)))
    return int(stamps[i]) if abs(int(stamps[i]) - stamp) <= max_dt_s * 1e9 else None
