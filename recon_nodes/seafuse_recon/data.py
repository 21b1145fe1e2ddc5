"""Frames, the pixel store the trainer samples rays from, and the transforms.json loader.

`load_transforms` reads nerfstudio / instant-ngp dataset folders: `transforms.json` (every 8th frame
held out) or `transforms_train.json` + `transforms_test.json`; intrinsics `fl_x fl_y cx cy w h` or
`camera_angle_x`, OpenCV distortion `k1 k2 p1 p2 k3` (images undistorted at load);
OpenGL camera-to-world `transform_matrix`; optional `depth_file_path` (.npy
metres, or 16-bit PNG times `depth_unit_scale_factor`, default 1e-3).
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from seafuse_recon.cameras import GL_TO_CV

LOG = logging.getLogger(__name__)


class DatasetError(ValueError):
    """A dataset folder or file is missing or malformed; the message names it."""


@dataclass
class Frame:
    """One posed image (camera RGB or LiDAR ambient)."""

    image: np.ndarray
    """[H x W x 3] uint8 RGB, or [H x W] float32 in [0, 1] for an ambient image."""
    intrinsics: np.ndarray
    """[4] fx, fy, cx, cy in pixels."""
    c2w: np.ndarray
    """[4 x 4] camera-to-world, optical convention (x right, y down, z forward)."""
    depth: np.ndarray | None = None
    """[H x W] z-depth in metres, 0 where unknown (depth map or projected LiDAR)."""
    free_range: np.ndarray | None = None
    """[H x W] metres along the pixel's ray that the LiDAR swept without a return (found empty), 0 = unknown."""
    gt_c2w: np.ndarray | None = None
    """[4 x 4] ground-truth pose when known (pose-refinement metrics)."""
    stamp_ns: int = 0
    """Capture time."""

    @property
    def modality(self) -> str:
        return "ambient" if self.image.ndim == 2 else "rgb"

    @property
    def size(self) -> tuple[int, int]:
        """(height, width)."""
        return int(self.image.shape[0]), int(self.image.shape[1])


class PixelStore:
    """All pixels of a list of frames, flattened so that rays of any frame sizes sample in one go."""

    def __init__(self, frames: list[Frame], slots: list[int] | None = None) -> None:
        if not frames:
            raise DatasetError("no frames to train on")
        self.frames = frames
        self.slots = torch.tensor(slots if slots is not None else list(range(len(frames))), dtype=torch.long)
        sizes = [f.size for f in frames]
        counts = torch.tensor([h * w for h, w in sizes])
        self.offsets = torch.cat([torch.zeros(1, dtype=torch.long), counts.cumsum(0)[:-1]])
        self.counts = counts
        self.widths = torch.tensor([w for _, w in sizes])
        self.intrinsics = torch.tensor(np.stack([f.intrinsics for f in frames]), dtype=torch.float32)
        self.c2w = torch.tensor(np.stack([f.c2w for f in frames]), dtype=torch.float32)
        self.is_ambient = torch.tensor([f.modality == "ambient" for f in frames])
        colors = [f.image.reshape(-1, 3) if f.modality == "rgb" else _ambient_as_rgb(f.image) for f in frames]
        self.colors = torch.from_numpy(np.concatenate(colors))  # [P x 3] uint8
        depth = [
            np.zeros(h * w, np.float32) if f.depth is None else f.depth.reshape(-1) for f, (h, w) in zip(frames, sizes)
        ]
        self.depth = torch.from_numpy(np.concatenate(depth).astype(np.float32))  # [P] z-depth, 0 = none
        self.depth_pixels = (self.depth > 0).nonzero()[:, 0]
        self.rgb_frames = (~self.is_ambient).nonzero()[:, 0]
        self.ambient_frames = self.is_ambient.nonzero()[:, 0]

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def nbytes(self) -> int:
        return int(self.colors.numel() * self.colors.element_size() + self.depth.numel() * 4)

    def sample(self, num: int, *, frames: torch.Tensor, generator: torch.Generator | None = None):
        """Random pixels of the given frame indices -> (frame idx [R], uv [R x 2], pixel idx [R])."""
        pick = frames[torch.randint(len(frames), (num,), generator=generator)]
        pix = (torch.rand(num, generator=generator) * self.counts[pick]).long().clamp(max=self.counts[pick] - 1)
        return pick, self.pixel_uv(pick, pix), self.offsets[pick] + pix

    def sample_depth(self, num: int, *, generator: torch.Generator | None = None):
        """Random pixels that carry depth (LiDAR / depth map) -> as `sample`, or None without depth."""
        pool = self.depth_pixels
        if pool.numel() == 0:
            return None
        gidx = pool[torch.randint(pool.numel(), (num,), generator=generator)]
        pick = torch.searchsorted(self.offsets, gidx, right=True) - 1
        return pick, self.pixel_uv(pick, gidx - self.offsets[pick]), gidx

    def pixel_uv(self, frame_idx: torch.Tensor, pix: torch.Tensor) -> torch.Tensor:
        w = self.widths[frame_idx]
        return torch.stack([(pix % w).float() + 0.5, (pix // w).float() + 0.5], dim=-1)


def _ambient_as_rgb(image: np.ndarray) -> np.ndarray:
    grey = np.clip(image.reshape(-1) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return np.repeat(grey[:, None], 3, axis=1)


# ---------------------------------------------------------------------------------------------
# transforms.json
# ---------------------------------------------------------------------------------------------
def _read_image(path: Path) -> np.ndarray:
    candidates = [path] if path.suffix else [path.with_suffix(s) for s in (".png", ".jpg", ".jpeg")]
    for p in candidates:
        if p.is_file():
            img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
            if img is None:
                raise DatasetError(f"cannot decode image {p}")
            if img.ndim == 2:
                img = np.repeat(img[:, :, None], 3, axis=2)
            if img.dtype != np.uint8:
                img = (img / 257).astype(np.uint8)
            if img.shape[2] == 4:  # RGBA on white, as the Blender synthetic scenes
                a = img[:, :, 3:4].astype(np.float32) / 255.0
                img = (img[:, :, :3] * a + 255.0 * (1 - a)).astype(np.uint8)
            return np.ascontiguousarray(img[:, :, ::-1])
    raise DatasetError(f"image {path} not found")


def _read_depth(path: Path, scale: float) -> np.ndarray:
    if not path.is_file():
        raise DatasetError(f"depth file {path} not found")
    if path.suffix == ".npy":
        return np.load(path).astype(np.float32)
    if path.suffix == ".npz":
        with np.load(path) as data:
            return data[data.files[0]].astype(np.float32)
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise DatasetError(f"cannot decode depth image {path}")
    return raw.astype(np.float32) * scale


def _value(meta: dict, frame: dict, key: str, default=None):
    """A transforms field: the frame's own value overrides the file's."""
    return frame.get(key, meta.get(key, default))


def _intrinsics(meta: dict, frame: dict, width: int, height: int) -> np.ndarray:
    get = lambda key: _value(meta, frame, key)  # noqa: E731
    if get("fl_x") is not None:
        fx = float(get("fl_x"))
        fy = float(get("fl_y") if get("fl_y") is not None else fx)
    elif get("camera_angle_x") is not None:
        fx = 0.5 * width / math.tan(0.5 * float(get("camera_angle_x")))
        fy = 0.5 * height / math.tan(0.5 * float(get("camera_angle_y"))) if get("camera_angle_y") else fx
    else:
        raise DatasetError("transforms has neither fl_x nor camera_angle_x")
    cx = float(get("cx")) if get("cx") is not None else width / 2
    cy = float(get("cy")) if get("cy") is not None else height / 2
    return np.array([fx, fy, cx, cy], dtype=np.float64)


def _undistort(image: np.ndarray, k: np.ndarray, meta: dict, frame: dict) -> np.ndarray:
    """The image as a pinhole camera with the same K sees it, where OpenCV radial-tangential
    coefficients k1 k2 p1 p2 (k3) are given; border pixels replicated (no black rim to learn)."""
    coeffs = np.array([float(_value(meta, frame, key, 0.0)) for key in ("k1", "k2", "p1", "p2", "k3")])
    if not coeffs.any():
        return image
    mat = np.array([[k[0], 0, k[2]], [0, k[1], k[3]], [0, 0, 1]])
    h, w = image.shape[:2]
    map_x, map_y = cv2.initUndistortRectifyMap(mat, coeffs, None, mat, (w, h), cv2.CV_32FC1)
    return cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def _load_frame(path: Path, meta: dict, fr: dict, i: int, *, downscale: int, depth_scale: float) -> Frame:
    """One entry of a transforms file; DatasetError names what is wrong with it."""
    if "file_path" not in fr or "transform_matrix" not in fr:
        raise DatasetError(f"frame {i} lacks file_path or transform_matrix")
    c2w = np.asarray(fr["transform_matrix"], dtype=np.float64)
    if c2w.shape == (3, 4):
        c2w = np.vstack([c2w, [0, 0, 0, 1]])
    if c2w.shape != (4, 4) or not np.isfinite(c2w).all():
        raise DatasetError(f"frame {i} has an invalid transform_matrix")
    image = _read_image(path.parent / fr["file_path"])
    h0, w0 = image.shape[:2]
    w_meta, h_meta = _value(meta, fr, "w", w0), _value(meta, fr, "h", h0)
    k = _intrinsics(meta, fr, int(w_meta), int(h_meta)) * np.array([w0, h0, w0, h0]) / np.array([w_meta, h_meta] * 2)
    image = _undistort(image, k, meta, fr)
    depth = _read_depth(path.parent / fr["depth_file_path"], depth_scale) if fr.get("depth_file_path") else None
    if downscale > 1:
        size = (w0 // downscale, h0 // downscale)
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
        if depth is not None:
            depth = cv2.resize(depth, size, interpolation=cv2.INTER_NEAREST)
        k = k / downscale
    return Frame(image=image, intrinsics=k, c2w=c2w @ GL_TO_CV, depth=depth, gt_c2w=c2w @ GL_TO_CV)


def load_transforms_file(path: Path, *, downscale: int = 1, min_frames: int = 1) -> list[Frame]:
    """Frames of one transforms JSON file, images undistorted and optionally downscaled.

    A frame whose image is missing or unreadable, or whose pose is missing or invalid, is skipped;
    one warning counts the skipped frames and names the first.

    Raises:
        DatasetError: the file is unreadable, lists no frames, or fewer than `min_frames` are usable.
    """
    try:
        meta = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"cannot read {path}: {exc}") from exc
    if not isinstance(meta.get("frames"), list) or not meta["frames"]:
        raise DatasetError(f"{path} has no frames")
    scale = float(meta.get("depth_unit_scale_factor", 1e-3))
    frames, problems = [], []
    for i, fr in enumerate(meta["frames"]):
        try:
            frames.append(_load_frame(path, meta, fr, i, downscale=downscale, depth_scale=scale))
        except DatasetError as exc:
            problems.append(str(exc))
    if problems:
        LOG.warning("%s: skipped %d of %d frames (first: %s); using %d", path, len(problems), len(meta["frames"]),
                    problems[0], len(frames))  # fmt: skip
    if len(frames) < min_frames:
        first = f"; first problem: {problems[0]}" if problems else ""
        raise DatasetError(f"{path}: {len(frames)} usable frames of {len(meta['frames'])}, need {min_frames}{first}")
    return frames


def load_transforms(
    folder: str | Path, *, downscale: int = 1, holdout_every: int = 8, min_frames: int = 1
) -> tuple[list[Frame], list[Frame]]:
    """(train, test) frames of a nerfstudio / instant-ngp dataset folder.

    With a single transforms.json, every `holdout_every`-th usable frame (0, 8, 16, ...) is held out
    (the LLFF / mip-NeRF 360 protocol); 0 holds out none.

    Raises:
        DatasetError: no transforms file, or fewer than `min_frames` usable training frames.
    """
    folder = Path(folder)
    train_file, test_file = folder / "transforms_train.json", folder / "transforms_test.json"
    if train_file.is_file():
        train = load_transforms_file(train_file, downscale=downscale, min_frames=min_frames)
        test = load_transforms_file(test_file, downscale=downscale, min_frames=0) if test_file.is_file() else []
        return train, test
    single = folder / "transforms.json"
    if not single.is_file():
        raise DatasetError(f"{folder} has neither transforms.json nor transforms_train.json")
    frames = load_transforms_file(single, downscale=downscale, min_frames=min_frames)
    if holdout_every <= 0 or len(frames) < 2:
        return frames, []
    test = [f for i, f in enumerate(frames) if i % holdout_every == 0]
    train = [f for i, f in enumerate(frames) if i % holdout_every != 0]
    if len(train) < min_frames:
        raise DatasetError(f"{single}: {len(train)} training frames after the hold-out, need {min_frames}")
    return train, test


def back_project(frame: Frame) -> np.ndarray:
    """Depth pixels (z-depth > 0) of a frame as camera-frame points [M x 3] (pixel centres), row-major."""
    if frame.depth is None:
        return np.zeros((0, 3))
    v, u = np.nonzero(frame.depth > 0)
    z = frame.depth[v, u].astype(np.float64)
    fx, fy, cx, cy = frame.intrinsics
    return np.stack([(u + 0.5 - cx) / fx * z, (v + 0.5 - cy) / fy * z, z], axis=1)


def measured_points(frame: Frame, *, max_points: int = 200000) -> np.ndarray:
    """[N x 3] world points a frame measures: its camera centre and (at most `max_points` of) its depth pixels."""
    pts = [frame.c2w[:3, 3][None]]
    if frame.depth is not None:
        cam = back_project(frame)
        cam = cam[:: max(1, len(cam) // max_points)]
        pts.append(cam @ frame.c2w[:3, :3].T + frame.c2w[:3, 3])
    return np.concatenate(pts)


def declared_box(folder: str | Path, frames: list[Frame]) -> np.ndarray | None:
    """The scene box [2 x 3] that a transforms.json declares with Instant-NGP's `aabb_scale`, in its world frame,
    grown to hold the cameras of `frames`; None when the folder declares none.

    Instant-NGP maps a position p to (p_y, p_z, p_x) * scale + offset (defaults 0.33 and 0.5) and renders the cube
    of side aabb_scale centred at 0.5: the capture states that its content lies inside that cube.

    Raises:
        DatasetError: aabb_scale is given with a scale or offset that is not a positive number / three numbers.
    """
    path = Path(folder) / "transforms.json"
    try:
        meta = json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, json.JSONDecodeError):
        return None
    aabb_scale = meta.get("aabb_scale")
    if not isinstance(aabb_scale, (int, float)) or aabb_scale <= 0:
        return None
    try:
        scale = float(meta.get("scale", 0.33))
        offset = np.broadcast_to(np.asarray(meta.get("offset", 0.5), dtype=np.float64), (3,))[[2, 0, 1]]
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"{path}: unreadable scale / offset of its aabb_scale ({exc})") from exc
    if not (np.isfinite(scale) and scale > 0 and np.isfinite(offset).all()):
        raise DatasetError(f"{path}: the scale of its aabb_scale must be > 0 and its offset finite")
    half = 0.5 * float(aabb_scale)
    box = np.stack([(0.5 - half - offset) / scale, (0.5 + half - offset) / scale])
    cameras = np.array([f.c2w[:3, 3] for f in frames]).reshape(-1, 3)
    return np.stack([np.minimum(box[0], cameras.min(axis=0, initial=np.inf)),
                     np.maximum(box[1], cameras.max(axis=0, initial=-np.inf))])  # fmt: skip


def scene_box(frames: list[Frame], *, margin: float = 0.1, max_points: int = 200000) -> np.ndarray:
    """Axis-aligned box [2 x 3] around the cameras and the points their depth maps see."""
    allp = np.concatenate([measured_points(f, max_points=max(1, max_points // len(frames))) for f in frames])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    if not any(f.depth is not None for f in frames):
        # Without depth, assume the scene is around the cameras' look-at region: grow the box.
        pad = np.maximum(hi - lo, 1.0)
        lo, hi = lo - pad, hi + pad
    ext = np.maximum(hi - lo, 1e-3)
    return np.stack([lo - margin * ext, hi + margin * ext])
