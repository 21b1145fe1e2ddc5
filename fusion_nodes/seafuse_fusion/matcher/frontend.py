"""Stream-side helpers of the matcher (no ROS): input checks, the pairing settings (the pairing itself is
`seafuse_common.stamps.StampPairer`), overlay drawing."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from seafuse_common.config import require


@dataclass
class PairingConfig:
    """Pairing of camera and ambient images by header stamp."""

    tolerance_s: float = 0.05
    """Max |stamp difference| for a camera and an ambient image to form a pair, seconds."""
    stale_s: float = 1.0
    """Buffered images older than this (vs the newest stamp seen) are dropped and counted, seconds."""
    queue: int = 8
    """Max buffered images per stream (oldest dropped and counted beyond)."""

    def validate(self) -> None:
        require(self.tolerance_s >= 0, "pairing.tolerance_s must be >= 0")
        require(self.stale_s > 0, "pairing.stale_s must be > 0")
        require(self.queue >= 1, "pairing.queue must be >= 1")


@dataclass
class StampedImage:
    stamp_ns: int
    topic: str
    image: np.ndarray
    frame_id: str = ""


def check_image(image: np.ndarray, *, saturated_fraction: float = 0.5) -> str | None:
    """Reason to reject an image array, or None: 'empty' (no pixels / constant), 'saturated'
    (more than `saturated_fraction` of the pixels at the dtype's maximum), 'not_finite'."""
    if image.size == 0:
        return "empty"
    if image.dtype.kind == "f" and not np.all(np.isfinite(image)):
        return "not_finite"
    if image.dtype.kind in "ui":
        top = np.iinfo(image.dtype).max
        if np.mean(image >= top) > saturated_fraction:
            return "saturated"
    if float(image.max()) == float(image.min()):
        return "empty"
    return None


def draw_overlay(image0: np.ndarray, image1: np.ndarray, kpts0, kpts1, inliers, *, max_lines: int = 150) -> np.ndarray:
    """Side-by-side RGB [max(h) x (w0 + w1) x 3] with matches: inliers green, outliers red; of more than
    max_lines matches every k-th is drawn (a panorama's grid would paint the canvas over)."""
    from .data import to_gray

    panels = [(np.repeat(to_gray(im)[..., None], 3, 2) * 255).astype(np.uint8) for im in (image0, image1)]
    h = max(p.shape[0] for p in panels)
    canvas = np.zeros((h, panels[0].shape[1] + panels[1].shape[1], 3), np.uint8)
    canvas[: panels[0].shape[0], : panels[0].shape[1]] = panels[0]
    canvas[: panels[1].shape[0], panels[0].shape[1] :] = panels[1]
    off = panels[0].shape[1]
    every = max(1, int(np.ceil(len(kpts0) / max_lines)))
    for (u0, v0), (u1, v1), ok in zip(np.asarray(kpts0)[::every], np.asarray(kpts1)[::every],
                                      np.asarray(inliers, bool)[::every]):  # fmt: skip
        colour = (0, 220, 0) if ok else (220, 0, 0)
        cv2.line(canvas, (round(u0), round(v0)), (round(u1) + off, round(v1)), colour, 1, cv2.LINE_AA)
    return canvas
