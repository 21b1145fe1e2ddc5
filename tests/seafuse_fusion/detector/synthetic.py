"""Tiny synthetic frames in the dataset's per-frame format (no simulator needed)."""

import numpy as np

from seafuse_fusion.detector.config import DetectorConfig

EXT_RADAR = np.eye(4, dtype=np.float32)
EXT_CAMERA = np.array([[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 1.5], [0, 0, 0, 1]], np.float32)


def synthetic_frames(n: int, cfg: DetectorConfig, seed: int = 0) -> list[dict]:
    """Frames with one boat and one buoy: radar returns on them, bright blobs in the image mask."""
    rng = np.random.default_rng(seed)
    h, w = cfg.model.image_height, cfg.model.image_width
    f = 0.5 * w / np.tan(np.radians(cfg.model.nominal_hfov_deg) / 2)
    k = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]], np.float32)
    frames = []
    for _ in range(n):
        boat = [rng.uniform(15, 40), rng.uniform(-8, 8), 0.5, 8.0, 3.0, 2.5, rng.uniform(-1, 1), 0]
        buoy = [rng.uniform(10, 30), rng.uniform(-5, 5), 0.3, 1.0, 1.0, 1.6, 0.0, 1]
        boxes = np.array([boat, buoy], np.float32)
        radar = np.concatenate([b[:3] + rng.normal(0, [b[3] / 4, b[4] / 4, 0.3], (6, 3)) for b in boxes])
        radar = np.c_[radar, rng.normal(0, 1, (len(radar), 2))].astype(np.float32)
        image = np.full((h, w, 3), 120, np.uint8)
        mask = np.zeros((h, w), np.uint8)
        for b in boxes:
            u = int(k[0, 2] - f * b[1] / b[0])
            if 2 <= u < w - 2:
                image[h // 2 - 3 : h // 2 + 3, u - 2 : u + 2] = 250
                mask[h // 2 - 3 : h // 2 + 3, u - 2 : u + 2] = int(b[7]) + 1
        frames.append({"image": image, "mask": mask, "radar": radar, "boxes": boxes, "camera_k": k,
                       "ext_camera": EXT_CAMERA, "ext_radar": EXT_RADAR, "stamp_ns": 0})  # fmt: skip
    return frames
