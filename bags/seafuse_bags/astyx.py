"""Reader of the Astyx HiRes2019 radar + camera dataset (Meyer and Kuschk, EuRAD 2019; CC BY-NC-SA 4.0).

Folder layout as published, one file per frame NNNNNN and sensor:

    radar_6455/NNNNNN.txt          X Y Z V_r Mag, metres in the radar frame, V_r m/s, Mag as published
    camera_front/NNNNNN.jpg        2048 x 618 RGB
    calibration/NNNNNN.json        per sensor T_to_ref_COS (sensor -> radar frame) and the camera K
    groundtruth_obj3d/NNNNNN.json  objects[]: classname, center3d, dimension3d (l, w, h),
                                   orientation_quat (w, x, y, z), occlusion (0 / 1 / 2)

base_link is the radar frame (the dataset's reference: x forward, y left, z up), so the radar
extrinsic is the identity and the camera extrinsic is its T_to_ref_COS. Plain NumPy; no rclpy.
Used by `seafuse bag import astyx` and by the detector's training and evaluation.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from seafuse_common.images import decode_image, jpeg_size, reduction_for

RADAR_FIELDS = ("x", "y", "z", "doppler", "magnitude")
"""Columns of `AstyxFrame.radar`: X, Y, Z (m), V_r (m/s, as published: not ego-motion compensated),
Mag (the published return magnitude, an uncalibrated level, not an RCS in dBsm)."""
IMAGE_SIZE = (2048, 618)
"""Published camera image width, height, pixels."""


class AstyxError(ValueError):
    """A frame's file is missing or unreadable; the message names the file and the frame."""


@dataclass
class AstyxFrame:
    """One frame in base_link (= the radar frame)."""

    index: int
    """Frame number (NNNNNN)."""
    rgb: np.ndarray
    """[H x W x 3] uint8 camera image."""
    radar: np.ndarray
    """[N x 5] float32 radar points, columns RADAR_FIELDS."""
    camera_k: np.ndarray
    """[3 x 3] intrinsics of `rgb`."""
    ext_camera: np.ndarray
    """[4 x 4] camera_optical pose in base_link (T_to_ref_COS of camera_front)."""
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 7), np.float32))
    """[M x 7] labelled boxes (x, y, z, l, w, h, yaw), metres / radians; yaw from the quaternion."""
    classnames: list[str] = field(default_factory=list)
    """[M] published class of each box (Car, Truck, Bus, Person, ...)."""
    occlusion: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    """[M] published occlusion of each box (0 visible, 1 partly, 2 mostly occluded)."""


def parse_frames(text: str) -> list[int]:
    """'240-299' or '0-9,20' -> frame numbers (ranges inclusive).

    Raises:
        ValueError: on a malformed range.
    """
    out: list[int] = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        first, sep, last = part.partition("-")
        if not first.isdigit() or (sep and not last.isdigit()):
            raise ValueError(f"bad frame range {part!r}: expected A-B or N")
        lo, hi = int(first), int(last) if sep else int(first)
        if hi < lo:
            raise ValueError(f"bad frame range {part!r}: {hi} < {lo}")
        out.extend(range(lo, hi + 1))
    return out


def frame_numbers(root: str | Path) -> list[int]:
    """Every frame number that has a radar file under root/radar_6455, sorted.

    Raises:
        AstyxError: root has no radar_6455 folder.
    """
    radar_dir = Path(root) / "radar_6455"
    if not radar_dir.is_dir():
        raise AstyxError(f"{radar_dir}: no such folder (not an Astyx HiRes2019 folder)")
    return sorted(int(p.stem) for p in radar_dir.glob("*.txt") if p.stem.isdigit())


def _path(root: Path, index: int, folder: str, suffix: str) -> Path:
    return root / folder / f"{index:06d}{suffix}"


def read_radar(path: Path, index: int) -> np.ndarray:
    """[N x 5] float32 points of one radar file (blank line, header line, then X Y Z V_r Mag rows).

    Raises:
        AstyxError: missing file, or rows that are not 5 finite numbers (a truncated file).
    """
    try:
        points = np.loadtxt(path, skiprows=2, dtype=np.float64, ndmin=2)
    except (OSError, ValueError) as exc:
        raise AstyxError(f"frame {index:06d}: radar file {path}: {exc}") from None
    if points.size and (points.shape[1] != 5 or not np.isfinite(points).all()):
        raise AstyxError(f"frame {index:06d}: radar file {path}: expected rows of 5 finite numbers")
    return points.reshape(-1, 5).astype(np.float32)


def _load_json(path: Path, index: int, what: str) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise AstyxError(f"frame {index:06d}: {what} file {path}: {exc}") from None


def read_calibration(path: Path, index: int) -> tuple[np.ndarray, np.ndarray]:
    """(K [3 x 3], camera pose in base_link [4 x 4]) of camera_front.

    Raises:
        AstyxError: missing or unreadable file, or no camera_front entry with K and T_to_ref_COS.
    """
    data = _load_json(path, index, "calibration")
    try:
        cam = next(s["calib_data"] for s in data["sensors"] if s["sensor_uid"] == "camera_front")
        k, ext = np.asarray(cam["K"], np.float64), np.asarray(cam["T_to_ref_COS"], np.float64)
    except (KeyError, TypeError, StopIteration, ValueError):
        raise AstyxError(f"frame {index:06d}: calibration file {path}: no camera_front K / T_to_ref_COS") from None
    if k.shape != (3, 3) or ext.shape != (4, 4):
        raise AstyxError(f"frame {index:06d}: calibration file {path}: K must be 3 x 3, T_to_ref_COS 4 x 4")
    return k, ext


def read_labels(path: Path, index: int) -> tuple[np.ndarray, list[str], np.ndarray]:
    """(boxes [M x 7], class names [M], occlusion [M]) of one label file.

    Raises:
        AstyxError: missing or unreadable file, or an object without classname / center3d / dimension3d /
            orientation_quat.
    """
    data = _load_json(path, index, "label")
    rows, names, occlusion = [], [], []
    try:
        for obj in data["objects"]:
            w, x, y, z = obj["orientation_quat"]
            yaw = Rotation.from_quat([x, y, z, w]).as_euler("ZYX")[0]
            rows.append([*obj["center3d"], *obj["dimension3d"], yaw])
            names.append(str(obj["classname"]))
            occlusion.append(int(obj.get("occlusion", 0)))
    except (KeyError, TypeError, ValueError) as exc:
        raise AstyxError(f"frame {index:06d}: label file {path}: bad object ({exc})") from None
    return np.asarray(rows, np.float32).reshape(-1, 7), names, np.asarray(occlusion, np.int64)


def read_image(path: Path, index: int, *, min_size: tuple[int, int] | None = None) -> tuple[np.ndarray, int]:
    """([618 x 2048 x 3] uint8 RGB, 1), or with min_size (w, h) the image decoded at the smallest 1/f scale
    covering it and that factor f (1, 2, 4 or 8).

    Raises:
        AstyxError: missing or undecodable file.
    """
    data = np.fromfile(path, np.uint8) if path.is_file() else np.zeros(0, np.uint8)
    size = jpeg_size(data)
    factor = 1 if min_size is None or size is None else reduction_for(size, min_size)
    full_colour = (1 << 30, 1 << 30)  # more than any image: factor 1, 3-channel BGR
    bgr = decode_image(data, min_size=min_size or full_colour) if data.size else None
    if bgr is None:
        raise AstyxError(f"frame {index:06d}: image file {path}: missing or not a decodable image")
    return bgr[:, :, 2::-1], factor


def read_frame(root: str | Path, index: int, *, labels: bool = True,
               image_min_size: tuple[int, int] | None = None) -> AstyxFrame:  # fmt: skip
    """One frame: image, radar, calibration and (given labels) its boxes; image_min_size (w, h) decodes
    the image at the smallest 1/2^k scale covering it, `camera_k` scaled to match.

    Raises:
        AstyxError: any of its files is missing or unreadable (the message names the file).
    """
    root = Path(root)
    radar = read_radar(_path(root, index, "radar_6455", ".txt"), index)
    k, ext = read_calibration(_path(root, index, "calibration", ".json"), index)
    rgb, factor = read_image(_path(root, index, "camera_front", ".jpg"), index, min_size=image_min_size)
    k = np.diag([1.0 / factor, 1.0 / factor, 1.0]) @ k
    frame = AstyxFrame(index=index, rgb=rgb, radar=radar, camera_k=k, ext_camera=ext)
    if labels:
        frame.boxes, frame.classnames, frame.occlusion = read_labels(label_path(root, index), index)
    return frame


FILES = (("radar_6455", ".txt"), ("calibration", ".json"), ("camera_front", ".jpg"), ("groundtruth_obj3d", ".json"))
"""(folder, suffix) of the four files of a frame."""


def frame_files(root: str | Path, index: int) -> list[Path]:
    """The four files of a frame (radar, calibration, image, labels), whether they exist or not."""
    return [_path(Path(root), index, folder, suffix) for folder, suffix in FILES]


def label_path(root: str | Path, index: int) -> Path:
    return _path(Path(root), index, "groundtruth_obj3d", ".json")


def box_corners(boxes: np.ndarray) -> np.ndarray:
    """[M x >=7] (x, y, z, l, w, h, yaw) -> [M x 8 x 3] corners in base_link."""
    b = np.asarray(boxes, np.float64).reshape(len(boxes), -1)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], np.float64)
    local = signs[None] * b[:, None, 3:6] / 2
    c, s = np.cos(b[:, 6]), np.sin(b[:, 6])
    x = c[:, None] * local[..., 0] - s[:, None] * local[..., 1]
    y = s[:, None] * local[..., 0] + c[:, None] * local[..., 1]
    return np.stack([x, y, local[..., 2]], -1) + b[:, None, :3]
