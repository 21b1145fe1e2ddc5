"""Frames from a bag (camera image, radar points, ground-truth boxes) for `seafuse detect eval`.

Pure data reading via rosbags (no rclpy): messages are decoded with the bag's own typestore. Ground
truth comes from /gt/boxes (BevBoxArray); boxes whose label is not a detector class are ignored
regions in the evaluation. A bag imported from a labelled data set may carry `gt_occlusion.json`
beside it (`{stamp_ns: [occlusion per /gt/boxes box]}`), which gives the per-difficulty scores.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from seafuse_bags.bagio import BagReader, typestore
from seafuse_bags.decoded import cloud_fields, image_array, stamp_ns
from seafuse_common.images import decode_image
from seafuse_fusion.detector.config import CLASSES
from seafuse_fusion.detector.types import Boxes

TOPICS = ("/camera/image_raw", "/radar/points", "/gt/boxes")
OCCLUSION_FILE = "gt_occlusion.json"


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


def box_rows(msg, classes: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Decoded BevBoxArray -> (boxes [M x 8] of the detector's classes, ignored boxes [K x 8] of the
    other labels, class -1); rows (x, y, z, l, w, h, yaw, class)."""
    rows = [[b.center.x, b.center.y, b.center.z, b.size.x, b.size.y, b.size.z, b.yaw,
             classes.index(b.label) if b.label in classes else -1] for b in msg.boxes]  # fmt: skip
    arr = np.asarray(rows, np.float32).reshape(-1, 8)
    return arr[arr[:, 7] >= 0], arr[arr[:, 7] < 0]


def read_bag_frames(path: str | Path, *, classes: tuple[str, ...] = CLASSES, intensity_field: str = "rcs",
                    max_dt_s: float = 0.05, compressed_min_size: tuple[int, int] | None = None) -> list[dict]:  # fmt: skip
    """[{'stamp_ns', 'rgb', 'radar' [N x 5] or None, 'boxes' [M x 8], 'ignore' [K x 8]
    (+ 'occlusion' [M] with gt_occlusion.json)}] for every image with ground truth.

    compressed_min_size: (w, h) to read the images from /camera/image_raw/compressed instead, decoded
    as the node with image_transport compressed decodes them (the smallest JPEG scale covering w x h).
    """
    store = typestore()
    image_topic = "/camera/image_raw" + ("/compressed" if compressed_min_size else "")
    images, radars, gts = {}, {}, {}
    with BagReader(path) as reader:
        for m in reader.messages((image_topic, *TOPICS[1:])):
            msg = store.deserialize_cdr(m.data, m.msgtype)
            target = {image_topic: images, "/radar/points": radars, "/gt/boxes": gts}[m.topic]
            target[stamp_ns(msg)] = msg
    occlusion_file = Path(path) / OCCLUSION_FILE
    occlusion = json.loads(occlusion_file.read_text()) if occlusion_file.is_file() else None
    r_stamps = np.array(sorted(radars), np.int64)
    g_stamps = np.array(sorted(gts), np.int64)
    frames = []
    fields = ("x", "y", "z", "doppler", intensity_field)
    for stamp in sorted(images):
        gt = _nearest(g_stamps, stamp, max_dt_s)
        if gt is None:
            continue
        rs = _nearest(r_stamps, stamp, max_dt_s)
        boxes, ignore = box_rows(gts[gt], classes)
        if compressed_min_size:
            rgb = decode_image(np.asarray(images[stamp].data, np.uint8), min_size=compressed_min_size)[:, :, ::-1]
        else:
            rgb = image_array(images[stamp])
        frame = {"stamp_ns": stamp, "rgb": rgb, "boxes": boxes, "ignore": ignore,
                 "radar": None if rs is None else cloud_fields(radars[rs], fields)}  # fmt: skip
        if occlusion is not None:
            levels = np.asarray(occlusion.get(str(gt), []), np.int64)
            labelled = np.array([b.label in classes for b in gts[gt].boxes], bool)
            frame["occlusion"] = levels[labelled] if len(levels) == len(labelled) else np.zeros(len(boxes), np.int64)
        frames.append(frame)
    return frames


def _nearest(stamps: np.ndarray, stamp: int, max_dt_s: float) -> int | None:
    if not len(stamps):
        return None
    i = int(np.argmin(np.abs(stamps - stamp)))
    return int(stamps[i]) if abs(int(stamps[i]) - stamp) <= max_dt_s * 1e9 else None
