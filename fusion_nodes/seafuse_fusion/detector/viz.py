"""BEV debug image: the BEV-Point raster with box outlines drawn on it."""

from __future__ import annotations

import cv2
import numpy as np

from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.geometry import corners
from seafuse_fusion.detector.types import Boxes

COLOURS = ((255, 80, 30), (255, 220, 0), (60, 230, 100), (150, 150, 255))


def draw_bev(raster: np.ndarray | None, boxes: Boxes, cfg: DetectorConfig, *, gt: Boxes | None = None) -> np.ndarray:
    """[S x S x C] raster in [0, 1] (or None; its first 3 channels are drawn) -> [S x S x 3] uint8 RGB with
    boxes (GT in white)."""
    s, r = cfg.encoder.size, cfg.encoder.range_m
    if raster is None:
        img = np.zeros((s, s, 3), np.uint8)
    else:
        img = (np.clip(raster[..., :3], 0, 1) * 255).astype(np.uint8).copy()
    scale = s / (2 * r)

    def to_px(xy):
        return np.stack([s / 2 - xy[..., 1] * scale, s / 2 - xy[..., 0] * scale], -1).round().astype(np.int32)

    for bx, colour in ((gt, None), (boxes, True)):
        if bx is None or not len(bx):
            continue
        for i, poly in enumerate(corners(bx.bev)):
            c = COLOURS[int(bx.class_id[i]) % len(COLOURS)] if colour else (255, 255, 255)
            cv2.polylines(img, [to_px(poly)], True, c, 1)
    return img
