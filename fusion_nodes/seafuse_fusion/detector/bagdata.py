"""Frames from a bag (camera image, radar points, ground-truth boxes) for `seafuse detect eval`.

Pure data reading via rosbags (no rclpy): messages are decoded with the bag's own typestore.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from seafuse_bags.bagio import BagReader, typestore
from seafuse_bags.decoded import cloud_fields, stamp_ns
from seafuse_fusion.detector.types import Boxes

TOPICS = ("/camera/image_raw", "/radar/points", "/gt/boxes")


def _image(msg) -> np.ndarray:
    raw = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.step)[:, : msg.width * 3]
    rgb = raw.reshape(msg.height, msg.width, 3)
    return rgb[:, :, ::-1].copy() if msg.encoding == "bgr8" else rgb.copy()


def _radar(msg) -> np.ndarray:
    return cloud_fields(msg, ("x", "y", "z", "doppler", "rcs"))


def _boxes(msg) -> Boxes:
    b = msg.boxes
    return Boxes(
        np.array([[x.center.x, x.center.y, x.center.z] for x in b], np.float32).reshape(-1, 3),
        np.array([[x.size.x, x.size.y, x.size.z] for x in b], np.float32).reshape(-1, 3),
        np.array([x.yaw for x in b], np.float32), np.array([x.class_id for x in b], np.int64),
        np.ones(len(b), np.float32), np.zeros((len(b), 3), np.float32),
    )  # fmt: skip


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
        frames.append({"stamp_ns": stamp, "rgb": _image(images[stamp]), "radar": None if rs is None else _radar(radars[rs]),
                       "gt": _boxes(gts[gt])})  # fmt: skip
    return frames


def _nearest(stamps: np.ndarray, stamp: int, max_dt_s: float) -> int | None:
    if not len(stamps):
        return None
    i = int(np.argmin(np.abs(stamps - stamp)))
    return int(stamps[i]) if abs(int(stamps[i]) - stamp) <= max_dt_s * 1e9 else None
