"""Training data from the simulator's harbor scene: recipes, .npz cache, torch Dataset.

Splits are disjoint by scene seed (train 1000+, val 5000+, test 9000+); every scene draws its sea
state, lighting, exposure and object mix/counts from its own seed. Frames are cached as one .npz
per scene under out/detector_data/<W>x<H>/<split>/ (not committed) at the network image resolution,
so networks of different input sizes are trained and benchmarked on the same scenes side by side.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import zipfile
from pathlib import Path

import cv2
import numpy as np
import torch

from seafuse_fusion.detector.augment import camera_projection, flipped_projection, mount_jitter, rotate_scene
from seafuse_fusion.detector.bev_point import encode
from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.geometry import rasterize_boxes
from seafuse_fusion.detector.infer import prepare_image
from seafuse_fusion.detector.losses import assign_targets
from seafuse_fusion.detector.types import Boxes

SPLIT_SEED = {"train": 1000, "val": 5000, "test": 9000}
DEFAULT_ROOT = Path(__file__).resolve().parents[3] / "out" / "detector_data"
MAX_BOXES = 48


def scene_recipe(split: str, index: int) -> dict:
    """Deterministic scene parameters of scene `index` of `split` (seed, sea state, lighting, counts)."""
    seed = SPLIT_SEED[split] + index
    rng = np.random.default_rng(seed)
    sun_el = rng.uniform(0.15, 1.3)
    sun_az = rng.uniform(-np.pi, np.pi)
    return {
        "seed": int(seed),
        "sea_state": float(rng.uniform(0.3, 3.0)),
        "boats": int(rng.integers(1, 9)),
        "buoys": int(rng.integers(2, 11)),
        "debris": int(rng.integers(1, 10)),
        "sun_dir": [
            float(np.cos(sun_el) * np.cos(sun_az)),
            float(np.cos(sun_el) * np.sin(sun_az)),
            float(np.sin(sun_el)),
        ],
        "ambient": float(rng.uniform(0.2, 0.6)),
        "exposure": float(rng.uniform(0.6, 1.4)),
        "start_s": float(rng.uniform(0.0, 30.0)),
    }


def make_harbor(recipe: dict):
    """The simulator scene of a recipe (LiDAR disabled: the detector needs camera + radar)."""
    from seafuse_bags.sim import make_config, make_scene

    base = make_config("harbor")
    camera = dataclasses.replace(base.camera, exposure=recipe["exposure"])
    lighting = dataclasses.replace(base.lighting, sun_dir=tuple(recipe["sun_dir"]), ambient=recipe["ambient"])
    return make_scene(
        "harbor", seed=recipe["seed"], lidar=None, camera=camera, lighting=lighting, sea_state=recipe["sea_state"],
        boats=recipe["boats"], buoys=recipe["buoys"], debris=recipe["debris"],
    )  # fmt: skip


def boxes_array(boxes: list, num_classes: int) -> np.ndarray:
    """Simulator Box list -> [M x 8] (x, y, z, l, w, h, yaw, class) of the detector's classes."""
    rows = [[*b.center, *b.size, b.yaw, b.class_id] for b in boxes if b.class_id < num_classes]
    return np.asarray(rows, np.float32).reshape(-1, 8)


def class_mask(frame, num_classes: int) -> np.ndarray:
    """[H x W] uint8 class + 1 per camera pixel (0 = background) from the simulator's object ids."""
    lut = {b.object_id: b.class_id + 1 for b in frame.boxes if b.class_id < num_classes}
    ids = frame.camera_object_id
    out = np.zeros(ids.shape, np.uint8)
    for oid, label in lut.items():
        out[ids == oid] = label
    return out


def structured_to_array(points) -> np.ndarray:
    """Structured radar points (x, y, z, doppler, rcs) -> [N x 5] float32."""
    if points is None or len(points) == 0:
        return np.zeros((0, 5), np.float32)
    return np.stack([points[f] for f in ("x", "y", "z", "doppler", "rcs")], axis=1).astype(np.float32)


def frame_record(frame, cfg: DetectorConfig) -> dict:
    """One simulator Frame -> the arrays cached per frame (network-resolution image and mask)."""
    k = len(cfg.classes)
    w, h = cfg.model.image_width, cfg.model.image_height
    scale = np.diag([w / frame.rgb.shape[1], h / frame.rgb.shape[0], 1.0])
    return {
        "image": prepare_image(frame.rgb, cfg),
        "mask": cv2.resize(class_mask(frame, k), (w, h), interpolation=cv2.INTER_NEAREST),
        "radar": structured_to_array(frame.radar_points),
        "boxes": boxes_array(frame.boxes, k),
        "camera_k": (scale @ frame.camera_k).astype(np.float32),
        "ext_camera": frame.extrinsics["camera"].astype(np.float32),
        "ext_radar": frame.extrinsics["radar"].astype(np.float32),
        "stamp_ns": np.int64(frame.stamp_ns),
    }


def render_key(recipe: dict, frames_per_scene: int, rate_hz: float, cfg: DetectorConfig) -> str:
    """Digest of everything a cached scene depends on: the simulator's source, the scene recipe,
    the sampling and the cached image size.

    A cache written by an older simulator must not be reused silently: the same seeds rendered by two
    simulator versions differ, and a network scored on stale renders reports the wrong figure.
    """
    digest = hashlib.sha256(_simulator_source_digest().encode())
    digest.update(repr((recipe, frames_per_scene, rate_hz, cfg.model.image_width, cfg.model.image_height)).encode())
    return digest.hexdigest()[:16]


@functools.cache
def _simulator_source_digest() -> str:
    """sha256 of the simulator package's Python sources (names and bytes), read once per process."""
    from seafuse_bags import sim

    digest = hashlib.sha256()
    for source in sorted(Path(sim.__file__).parent.glob("*.py")):
        digest.update(source.name.encode() + source.read_bytes())
    return digest.hexdigest()


def cached_render_key(path: Path) -> str | None:
    """The render key stored in a cached scene, None for a missing, unreadable or unkeyed file."""
    try:
        with np.load(path) as z:
            return str(z["render_key"]) if "render_key" in z.files else None
    except (OSError, ValueError, zipfile.BadZipFile):
        return None


def save_scene(path: Path, records: list[dict], recipe: dict, key: str) -> None:
    """Stack per-frame records into one .npz (radar points concatenated with offsets, boxes padded)."""
    n = len(records)
    boxes = np.zeros((n, MAX_BOXES, 8), np.float32)
    counts = np.zeros(n, np.int64)
    for i, r in enumerate(records):
        counts[i] = min(len(r["boxes"]), MAX_BOXES)
        boxes[i, : counts[i]] = r["boxes"][: counts[i]]
    radar_counts = np.array([len(r["radar"]) for r in records], np.int64)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(
        tmp, image=np.stack([r["image"] for r in records]), mask=np.stack([r["mask"] for r in records]),
        radar=np.concatenate([r["radar"] for r in records]), radar_counts=radar_counts, boxes=boxes,
        box_counts=counts, camera_k=np.stack([r["camera_k"] for r in records]),
        ext_camera=np.stack([r["ext_camera"] for r in records]), ext_radar=np.stack([r["ext_radar"] for r in records]),
        stamp_ns=np.array([r["stamp_ns"] for r in records]), recipe=np.array(repr(recipe)),
        render_key=np.array(key),
    )  # fmt: skip
    tmp.rename(path)


def split_dir(root: str | Path, split: str, cfg: DetectorConfig) -> Path:
    """The cache folder of a split at the network image size of cfg: root/<W>x<H>/<split>."""
    return Path(root) / f"{cfg.model.image_width}x{cfg.model.image_height}" / split


def generate_split(split: str, scenes: int, frames_per_scene: int, *, cfg: DetectorConfig, root: Path = DEFAULT_ROOT,
                   rate_hz: float = 1.0, log=print) -> list[Path]:  # fmt: skip
    """Render (or reuse cached) scenes 0..scenes-1 of a split; returns the .npz paths.

    A cached scene is reused only when its render key (`render_key`) matches, else it is rendered again.
    """
    paths = []
    for i in range(scenes):
        path = split_dir(root, split, cfg) / f"scene_{i:04d}.npz"
        paths.append(path)
        recipe = scene_recipe(split, i)
        key = render_key(recipe, frames_per_scene, rate_hz, cfg)
        if cached_render_key(path) == key:
            continue
        scene = make_harbor(recipe)
        frames = scene.frames(seconds=frames_per_scene / rate_hz, rate_hz=rate_hz, start_s=recipe["start_s"],
                              sensors=("camera", "radar"))  # fmt: skip
        save_scene(path, [frame_record(f, cfg) for f in frames], recipe, key)
        log(f"[{split}] scene {i + 1}/{scenes} -> {path}")
    return paths


def load_frames(paths: list[Path]) -> list[dict]:
    """Per-frame dicts (image, mask, radar [N x 5], boxes [M x 8], camera_k, ext_*) from scene .npz files.

    Each array is read once per scene and every frame gets its own copy: indexing `z[name]` per frame
    would decompress the whole array again each time and keep it alive behind the frame's view (20x
    the memory: 16 GB for the 2400 training frames at 320 x 240).
    """
    frames = []
    for path in paths:
        with np.load(path) as z:
            arrays = {name: z[name] for name in z.files}
        offsets = np.concatenate([[0], np.cumsum(arrays["radar_counts"])])
        for i in range(len(arrays["image"])):
            frames.append({
                "image": arrays["image"][i].copy(), "mask": arrays["mask"][i].copy(),
                "radar": arrays["radar"][offsets[i] : offsets[i + 1]].copy(),
                "boxes": arrays["boxes"][i, : arrays["box_counts"][i]].copy(), "camera_k": arrays["camera_k"][i].copy(),
                "ext_camera": arrays["ext_camera"][i].copy(), "ext_radar": arrays["ext_radar"][i].copy(),
                "stamp_ns": int(arrays["stamp_ns"][i]),
            })  # fmt: skip
    return frames


def gt_boxes(boxes: np.ndarray) -> Boxes:
    """[M x 8] -> Boxes (score 1)."""
    return Boxes(boxes[:, 0:3].copy(), boxes[:, 3:6].copy(), boxes[:, 6].copy(), boxes[:, 7].astype(np.int64),
                 np.ones(len(boxes), np.float32), np.zeros((len(boxes), 3), np.float32))  # fmt: skip


def fv_label(mask: np.ndarray, cfg: DetectorConfig) -> np.ndarray:
    """[H x W] class mask -> [Zf x Wf] FV label: the class covering >= 5 % of a cell, else background."""
    k = len(cfg.classes)
    rows, cols = cfg.model.fv_rows, cfg.model.image_width // 8
    onehot = np.stack([(mask == c + 1).astype(np.float32) for c in range(k)], -1)
    cover = cv2.resize(onehot, (cols, rows), interpolation=cv2.INTER_AREA).reshape(rows, cols, k)
    return np.where(cover.max(-1) >= 0.05, cover.argmax(-1) + 1, 0).astype(np.int64)


class DetectionDataset(torch.utils.data.Dataset):
    """Frames -> network inputs and targets; `flip` mirrors y (image, raster, masks, boxes);
    `mount_noise_deg` > 0 warps image and mask as a camera with a randomly rotated mount sees them;
    `scene_rotation_deg` > 0 turns the whole scene (radar, boxes, image) by up to that angle about z;
    `point_dropout` > 0 drops a random fraction, up to that, of the radar points."""

    def __init__(self, frames: list[dict], cfg: DetectorConfig, *, flip: bool = False, seed: int = 0,
                 mount_noise_deg: float = 0.0, radar_dropout: float = 0.0,
                 scene_rotation_deg: float = 0.0, point_dropout: float = 0.0) -> None:  # fmt: skip
        self.frames, self.cfg, self.flip = frames, cfg, flip
        self.mount_noise_deg = mount_noise_deg
        self.scene_rotation_deg = scene_rotation_deg
        self.point_dropout = point_dropout
        self.radar_dropout = radar_dropout
        self._empty_raster = encode(np.zeros((0, 5), np.float32), cfg.encoder).astype(np.float32)
        self.rng = np.random.default_rng(seed)
        # Rasters are cached as uint8: the encoder output is in [0, 1] and 1/255 steps are plenty.
        self._rasters: dict[int, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.frames)

    def raster(self, i: int) -> np.ndarray:
        if i not in self._rasters:
            self._rasters[i] = np.round(encode(self.frames[i]["radar"], self.cfg.encoder) * 255).astype(np.uint8)
        return self._rasters[i].astype(np.float32) / 255.0

    def __getitem__(self, i: int) -> dict:
        f, g = self.frames[i], self.cfg.grid
        if self.scene_rotation_deg > 0:
            f = rotate_scene(f, np.radians(self.rng.uniform(-self.scene_rotation_deg, self.scene_rotation_deg)))
        if self.point_dropout > 0:
            keep = self.rng.random(len(f["radar"])) >= self.rng.uniform(0, self.point_dropout)
            f = {**f, "radar": f["radar"][keep]}
        if self.scene_rotation_deg > 0 or self.point_dropout > 0:  # a new raster for the changed points
            raster = encode(f["radar"], self.cfg.encoder).astype(np.float32)
        else:
            raster = self.raster(i)
        image, mask, boxes = f["image"], f["mask"], f["boxes"].copy()
        # Drawn only when enabled, so the random sequence of the recipes without it stays the same.
        if self.radar_dropout > 0 and self.rng.random() < self.radar_dropout:
            raster = self._empty_raster  # what the encoder makes of an empty cloud (camera-only frame)
        # The calibration (only the calibrated-lift baseline reads it): mount jitter leaves it nominal.
        projection = camera_projection(f["camera_k"], f["ext_camera"])
        if self.mount_noise_deg > 0:
            image, mask = mount_jitter(image, mask, f["camera_k"], self.mount_noise_deg, self.rng)
        if self.flip and self.rng.random() < 0.5:
            image, raster, mask = image[:, ::-1], raster[:, :, ::-1], mask[:, ::-1]
            projection = flipped_projection(projection, image.shape[1])
            boxes[:, 1] *= -1
            boxes[:, 6] *= -1
        index, boxes = assign_targets(boxes, self.cfg)
        padded = np.zeros((MAX_BOXES, 8), np.float32)
        padded[: len(boxes)] = boxes[:MAX_BOXES]
        bev = rasterize_boxes(boxes[:, [0, 1, 3, 4, 6]], boxes[:, 7], x_max=g.x_max, y_half=g.y_half,
                              rows=g.cells_x, cols=g.cells_y)  # fmt: skip
        return {
            "image": torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1).float() / 255.0,
            "raster": torch.from_numpy(np.ascontiguousarray(raster)),
            "projection": torch.from_numpy(projection),
            "index": torch.from_numpy(index),
            "boxes": torch.from_numpy(padded),
            "fv_label": torch.from_numpy(fv_label(np.ascontiguousarray(mask), self.cfg)),
            "bev_label": torch.from_numpy(bev),
        }
