"""Astyx HiRes2019 frames as detector records: images at the network size, FV masks, boxes of the
detector's classes, ignored boxes of the others; cached under out/detector_data/astyx/<W>x<H>/.

The data set's licence is CC BY-NC-SA 4.0: the cache is derived data and is not committed.
"""

from __future__ import annotations

import hashlib
import os
import zipfile
from pathlib import Path

import cv2
import numpy as np

from seafuse_bags.astyx import AstyxError, AstyxFrame, box_corners, frame_files, read_frame
from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.infer import prepare_image

CLASS_MAP = {"Car": "car"}
"""Published class name -> detector class. Only Car has enough instances in frames 0-299 to train
and score (Car 1596, Truck 58, Person 9, Bus 7); the other classes are ignored regions."""
DEFAULT_CACHE = Path(__file__).resolve().parents[3] / "out" / "detector_data" / "astyx"
"""Cache of the frames at the network input size (derived data: not committed)."""


def box_rows(frame: AstyxFrame, classes: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(boxes [M x 8] of the detector's classes, their occlusion [M], ignored boxes [K x 8] of the other
    published classes with class -1); rows (x, y, z, l, w, h, yaw, class)."""
    ids = np.array([classes.index(CLASS_MAP[n]) if CLASS_MAP.get(n) in classes else -1 for n in frame.classnames])
    rows = np.concatenate([frame.boxes, ids.reshape(-1, 1)], axis=1).astype(np.float32).reshape(-1, 8)
    keep = ids >= 0 if len(ids) else np.zeros(0, bool)
    return rows[keep], frame.occlusion[keep], rows[~keep]


def class_mask(boxes: np.ndarray, camera_k: np.ndarray, ext_camera: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """[H x W] uint8 class + 1 per pixel (0 = background): each box's projected hull, far boxes first so
    near ones cover them. The FV label of the view-decoupling MLP (paper 003 projects the 3D boxes with
    the calibration at labelling time; the network itself never sees the calibration).

    Args:
        boxes: [M x 8] boxes in base_link; a box with a corner within 0.5 m of the image plane is skipped.
        camera_k: [3 x 3] intrinsics at `size`; ext_camera: [4 x 4] camera pose in base_link.
        size: (width, height) of the mask, pixels.
    """
    w, h = size
    mask = np.zeros((h, w), np.uint8)
    if not len(boxes):
        return mask
    rot, t = ext_camera[:3, :3], ext_camera[:3, 3]
    cam = (box_corners(boxes) - t) @ rot  # [M x 8 x 3] in camera_optical
    for i in np.argsort(-np.linalg.norm(boxes[:, :2], axis=1)):
        if (cam[i, :, 2] < 0.5).any():
            continue
        uv = cam[i] @ np.asarray(camera_k, np.float64).T
        hull = cv2.convexHull(np.round(uv[:, :2] / uv[:, 2:3]).astype(np.int32))
        cv2.fillConvexPoly(mask, hull, int(boxes[i, 7]) + 1)
    return mask


def frame_record(frame: AstyxFrame, cfg: DetectorConfig) -> dict:
    """One frame -> the per-frame arrays the detector's training and evaluation read (the keys of
    `dataset.load_frames`, plus 'index', 'occlusion' and 'ignore'), the image at the network size."""
    w, h = cfg.model.image_width, cfg.model.image_height
    k = np.diag([w / frame.rgb.shape[1], h / frame.rgb.shape[0], 1.0]) @ frame.camera_k
    boxes, occlusion, ignore = box_rows(frame, cfg.classes)
    return {
        "image": prepare_image(frame.rgb, cfg),
        "mask": class_mask(boxes, k, frame.ext_camera, (w, h)),
        "radar": frame.radar,
        "boxes": boxes,
        "camera_k": k.astype(np.float32),
        "ext_camera": frame.ext_camera.astype(np.float32),
        "ext_radar": np.eye(4, dtype=np.float32),
        "stamp_ns": 0,
        "index": frame.index,
        "occlusion": occlusion,
        "ignore": ignore,
    }


def _record_key(root: Path, index: int, cfg: DetectorConfig) -> str:
    """Digest of what a cached record depends on: its four files (size, mtime), the reader, the image
    decoder and this module, and the network input size and classes."""
    from seafuse_bags import astyx
    from seafuse_common import images

    digest = hashlib.sha256(b"".join(Path(f).read_bytes() for f in (__file__, astyx.__file__, images.__file__)))
    for path in frame_files(root, index):
        stat = path.stat() if path.exists() else None
        digest.update(repr((path.name, stat and (stat.st_size, stat.st_mtime_ns))).encode())
    digest.update(repr((cfg.model.image_width, cfg.model.image_height, cfg.classes)).encode())
    return digest.hexdigest()[:16]


def load_records(root: str | Path, indices: list[int], cfg: DetectorConfig, *, cache: Path | None = DEFAULT_CACHE,
                 log=print) -> tuple[list[dict], list[str]]:  # fmt: skip
    """Records of the given frames (`frame_record`), cached as cache/<W>x<H>/NNNNNN.npz.

    Returns (records in frame order, one message per skipped frame). A frame with a missing or
    unreadable file is skipped with an AstyxError message naming the file; the others load.
    """
    root = Path(root)
    folder = None if cache is None else Path(cache) / f"{cfg.model.image_width}x{cfg.model.image_height}"
    records, skipped = [], []
    for index in indices:
        key = _record_key(root, index, cfg)
        path = None if folder is None else folder / f"{index:06d}.npz"
        record = _read_cached(path, key)
        if record is None:
            try:
                # Decoded as the node decodes its compressed input: at the scale that covers the network.
                size = (cfg.model.image_width, cfg.model.image_height)
                record = frame_record(read_frame(root, index, image_min_size=size), cfg)
            except AstyxError as exc:
                skipped.append(str(exc))
                log(f"skipped: {exc}")
                continue
            if path is not None:
                _write_cached(path, record, key)
        records.append(record)
    return records, skipped


def _read_cached(path: Path | None, key: str) -> dict | None:
    if path is None or not path.exists():
        return None
    try:
        with np.load(path) as z:
            if str(z["key"]) != key:
                return None
            record = {name: z[name] for name in z.files if name != "key"}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile):
        return None
    record["index"], record["stamp_ns"] = int(record["index"]), int(record["stamp_ns"])
    return record


def _write_cached(path: Path, record: dict, key: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")  # per process: two trainings may fill the cache at once
    np.savez(tmp, key=np.array(key), **record)
    tmp.replace(path)
