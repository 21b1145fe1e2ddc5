"""Frame selection (paper 001): reject blurred or noisy frames, keep keyframes by pose novelty in a
bounded buffer."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from seafuse_recon.config import FrameSelectConfig


def sharpness(image: np.ndarray) -> float:
    """Variance of the Laplacian of the grey image (low = blurred)."""
    grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    return float(cv2.Laplacian(grey.astype(np.float32), cv2.CV_32F).var())


def noise_sigma(image: np.ndarray) -> float:
    """Immerkaer's fast noise estimate: sigma of the image noise in grey levels."""
    grey = (image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)).astype(np.float32)
    kernel = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)
    h, w = grey.shape
    conv = np.abs(cv2.filter2D(grey, -1, kernel)[1:-1, 1:-1])
    return float(np.sqrt(np.pi / 2) * conv.sum() / (6.0 * max(w - 2, 1) * max(h - 2, 1)))


def pose_distance(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(translation m, rotation deg) between two 4x4 poses."""
    rel = np.linalg.inv(a) @ b
    cos = np.clip((np.trace(rel[:3, :3]) - 1) / 2, -1.0, 1.0)
    return float(np.linalg.norm(rel[:3, 3])), float(np.degrees(np.arccos(cos)))


@dataclass
class Decision:
    """What the selector did with a frame."""

    accepted: bool
    keyframe: bool
    reason: str
    drop_index: int | None = None
    """Index of the keyframe to remove to make room (buffer full)."""


class FrameSelector:
    """Scores incoming frames and decides which become keyframes."""

    def __init__(self, config: FrameSelectConfig) -> None:
        self.config = config
        self.sharpness_history: list[float] = []
        self.poses: list[np.ndarray] = []

    def reset(self) -> None:
        self.sharpness_history.clear()
        self.poses.clear()

    def quality(self, image: np.ndarray) -> tuple[bool, str]:
        """Blur / noise test against the running median of accepted frames."""
        if (image.ndim == 3 and image.dtype == np.uint8) or image.ndim == 2:
            s = sharpness(image)
            hist = self.sharpness_history[-50:]
            if len(hist) >= 3 and s < self.config.min_sharpness_ratio * float(np.median(hist)):
                return False, "blurred"
            n = noise_sigma(image if image.dtype == np.uint8 else (image * 255.0))
            if n > self.config.max_noise:
                return False, "noisy"
            self.sharpness_history.append(s)
        return True, "ok"

    def decide(self, image: np.ndarray, c2w: np.ndarray) -> Decision:
        """Accept/reject a frame and say whether it is a new keyframe (and which one to drop)."""
        ok, reason = self.quality(image)
        if not ok:
            return Decision(False, False, reason)
        if self.poses:
            dists = [pose_distance(p, c2w) for p in self.poses]
            near_t = min(d[0] for d in dists)
            near_r = min(d[1] for d in dists)
            if near_t < self.config.min_translation_m and near_r < self.config.min_rotation_deg:
                return Decision(True, False, "not novel")
        drop = None
        if len(self.poses) >= self.config.max_keyframes:
            drop = self._least_novel()
            self.poses.pop(drop)
        self.poses.append(np.array(c2w, dtype=np.float64))
        return Decision(True, True, "keyframe", drop_index=drop)

    def _least_novel(self) -> int:
        """The keyframe closest to its nearest neighbour (most redundant)."""
        pos = np.stack([p[:3, 3] for p in self.poses])
        d = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + np.eye(len(pos)) * 1e9
        return int(np.argmin(d.min(axis=1)))
