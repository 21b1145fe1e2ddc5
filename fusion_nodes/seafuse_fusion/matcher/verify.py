"""Dense cross-modal verification of homography hypotheses (CFOG: channel features of oriented gradients).

Why: the attention matcher carries an absolute-position prior (positional embeddings in the
queries and keys of both images), so under a wrong rotation it still returns a consistent set of
"same place" matches, and counting inliers picks that wrong fit (on SRIF depth 41-60 the 0 deg
fit had 54-125 MAGSAC inliers on every pair, right or wrong). A dense score that does not come from
the matches ranks the hypotheses instead: image 1 is warped into image 0 by each hypothesis and
compared on oriented-gradient channels (Ye et al., CFOG, 2019). Orientation is taken modulo
180 deg and the magnitude is per-pixel normalised, so the score survives contrast inversion and
the intensity remapping between modalities that defeats raw-intensity correlation (ECC on gradient
magnitude halved PCK on the real pairs, docs/matcher.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from seafuse_bags.config import require

from .data import to_gray


@dataclass
class VerifyConfig:
    """Dense verification of the fits (one per rotation, match source and motion model)."""

    enabled: bool = True
    """Rank the hypotheses by the dense CFOG score; false = most inliers wins (paper 000 pipeline)."""
    side: int = 256
    """Longer side of image 0 at which the score is computed, pixels (256 beat 128 on the validation
    pairs: SRIF infrared 1-20 PCK@5 25.1 -> 29.0, depth 1-20 42.3 -> 42.6, sim seeds 200/300 +2.3/+1.0)."""
    sigma_px: float = 3.0
    """Gaussian smoothing of the oriented-gradient channels, pixels at `side`."""
    bins: int = 9
    """Orientation channels over [0, 180) deg."""
    min_overlap: float = 0.25
    """A hypothesis that maps less than this fraction of image 0 into image 1 scores -1."""

    def validate(self) -> None:
        require(self.side >= 32, "verify.side must be >= 32")
        require(self.sigma_px > 0, "verify.sigma_px must be > 0")
        require(self.bins >= 2, "verify.bins must be >= 2")
        require(0 < self.min_overlap <= 1, "verify.min_overlap must be in (0, 1]")


def cfog(gray: np.ndarray, *, sigma_px: float, bins: int) -> np.ndarray:
    """Grey image [h x w] -> [bins x h x w] oriented-gradient channels, unit norm per pixel.

    Channel k holds |g . (cos t_k, sin t_k)|, t_k = k * 180 / bins deg (sign-free: a contrast
    inversion gives the same channels), Gaussian-smoothed in space and [1 2 1]/4 across orientation.
    """
    g = np.asarray(gray, np.float32)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    theta = np.arange(bins, dtype=np.float32) * np.float32(np.pi / bins)
    channels = np.abs(gx[None] * np.cos(theta)[:, None, None] + gy[None] * np.sin(theta)[:, None, None])
    channels = np.stack([cv2.GaussianBlur(c, (0, 0), sigma_px) for c in channels])
    channels = 0.25 * np.roll(channels, 1, 0) + 0.5 * channels + 0.25 * np.roll(channels, -1, 0)
    return channels / (np.linalg.norm(channels, axis=0, keepdims=True) + 1e-3)


class DenseVerifier:
    """Holds image 0's channels; `score(H)` = masked ZNCC of image 1 warped into image 0 by H."""

    def __init__(self, image0: np.ndarray, image1: np.ndarray, config: VerifyConfig | None = None) -> None:
        self.config = config or VerifyConfig()
        self.config.validate()
        g0, self._g1 = to_gray(image0), to_gray(image1)
        self._scale = self.config.side / max(g0.shape)
        small = cv2.resize(g0, None, fx=self._scale, fy=self._scale, interpolation=cv2.INTER_AREA)
        self._shape = small.shape
        self._channels0 = cfog(small, sigma_px=self.config.sigma_px, bins=self.config.bins)
        self._ones1 = np.ones_like(self._g1)

    def score(self, H: np.ndarray) -> float:
        """ZNCC in [-1, 1] of the channels over the overlap; -1 when the overlap is too small.

        H: [3 x 3] mapping image-0 pixels to image-1 pixels (as received).
        """
        h, w = self._shape
        small_to_1 = np.asarray(H, np.float64) @ np.diag([1 / self._scale, 1 / self._scale, 1.0])
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        try:
            warped = cv2.warpPerspective(self._g1, small_to_1, (w, h), flags=flags, borderValue=0)
            mask = cv2.warpPerspective(self._ones1, small_to_1, (w, h), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP)
        except cv2.error:
            return -1.0
        mask = cv2.erode(mask, np.ones((5, 5), np.uint8))  # the warped image edge is a false gradient
        count = float(mask.sum())
        if count < self.config.min_overlap * h * w:
            return -1.0
        a = self._channels0 * mask
        b = cfog(warped, sigma_px=self.config.sigma_px, bins=self.config.bins) * mask
        a = a - a.sum(axis=(1, 2), keepdims=True) / count * mask
        b = b - b.sum(axis=(1, 2), keepdims=True) / count * mask
        return float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum() + 1e-12))
