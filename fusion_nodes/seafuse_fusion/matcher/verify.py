"""Dense cross-modal verification of homography hypotheses (CFOG: channel features of oriented gradients).

Why: the attention matcher carries an absolute-position prior (positional embeddings in the
queries and keys of both images), so under a wrong rotation it still returns a consistent set of
"same place" matches, and counting inliers picks that wrong fit. A dense score that does not come from
the matches ranks the hypotheses instead: image 1 is warped into image 0 by each hypothesis and
compared on oriented-gradient channels (Ye et al., CFOG, 2019). Orientation is taken modulo
180 deg and the magnitude is per-pixel normalised, so the score survives contrast inversion and
the intensity remapping between modalities that defeats raw-intensity correlation (ECC on gradient
magnitude lost on the real pairs, docs/history/matcher.md).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from seafuse_common.config import require

from .data import to_gray

CFOG_BLOCK = 8192
"""Pixels per block of the orientation products in `cfog` (a cache-size choice, not a result knob)."""


@dataclass
class VerifyConfig:
    """Dense verification of the fits (one per rotation, match source and motion model)."""

    enabled: bool = True
    """Rank the fits by the dense CFOG score; false = most inliers wins (paper 000's pipeline)."""
    side: int = 256
    """Longer side of image 0 for the score, px, >= 32."""
    sigma_px: float = 3.0
    """Gaussian smoothing of the oriented-gradient channels, pixels at `side`."""
    bins: int = 9
    """Orientation channels over [0, 180) deg."""
    min_overlap: float = 0.25
    """A hypothesis that maps less than this fraction of image 0 into image 1 scores -1."""
    harmonics: int = 2
    """0 = score on the orientation channels; h >= 1 = on their first 2 h + 1 Fourier components, <= (bins - 1) / 2."""

    def validate(self) -> None:
        require(self.side >= 32, "verify.side must be >= 32")
        require(self.sigma_px > 0, "verify.sigma_px must be > 0")
        require(self.bins >= 2, "verify.bins must be >= 2")
        require(0 < self.min_overlap <= 1, "verify.min_overlap must be in (0, 1]")
        require(
            self.harmonics >= 0 and 2 * self.harmonics + 1 <= self.bins,
            f"verify.harmonics must be in [0, (bins - 1) / 2], got {self.harmonics} for {self.bins} bins",
        )


def cfog(gray: np.ndarray, *, sigma_px: float, bins: int, harmonics: int = 0) -> np.ndarray:
    """Grey image [h x w] -> [bins x h x w] oriented-gradient channels, unit norm per pixel.

    Channel k holds |g . (cos t_k, sin t_k)|, t_k = k * 180 / bins deg (sign-free: a contrast
    inversion gives the same channels), Gaussian-smoothed in space and [1 2 1]/4 across orientation
    (both linear, so the orientation mix runs first, as one small matrix product).
    harmonics h >= 1: [2 h + 1 x h x w], the channels' first Fourier components over orientation in an
    orthonormal basis (`_fourier_rows`), taken before the blur (linear too), so only those planes are blurred;
    dot products and sums over channels are those of the bins channels, less the dropped components.
    """
    g = np.asarray(gray, np.float32)
    h, w = g.shape
    grad = np.stack([cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)])
    grad = grad.reshape(2, -1)
    to_channels = _channel_transform(bins, harmonics)
    flat = np.empty((len(to_channels), h * w), np.float32)
    # Blocks of pixels that stay in cache: one product over a 256 x 256 image took 3.3 ms, its blocks
    # 0.3 ms, with the same values (each output column is the same dot product either way).
    for start in range(0, h * w, CFOG_BLOCK):
        block = slice(start, start + CFOG_BLOCK)
        np.matmul(to_channels, np.abs(_directions(bins) @ grad[:, block]), out=flat[:, block])
    channels = flat.reshape(len(to_channels), h, w)
    for plane in channels:  # one call per plane: faster than one multi-channel blur here (docs/history/matcher.md)
        cv2.GaussianBlur(plane, (0, 0), sigma_px, dst=plane)
    flat /= np.sqrt(np.einsum("kp,kp->p", flat, flat)) + 1e-3
    return channels


@functools.cache
def _directions(bins: int) -> np.ndarray:
    """[bins x 2] unit vectors of the orientation channels."""
    theta = np.arange(bins) * np.pi / bins
    return _read_only(np.stack([np.cos(theta), np.sin(theta)], axis=1).astype(np.float32))


@functools.cache
def _orientation_mix(bins: int) -> np.ndarray:
    """[bins x bins] circular [1 2 1]/4 smoothing across orientation channels."""
    eye = np.eye(bins)
    return _read_only((0.5 * eye + 0.25 * np.roll(eye, 1, axis=0) + 0.25 * np.roll(eye, -1, axis=0)).astype(np.float32))


@functools.cache
def _fourier_rows(bins: int, harmonics: int) -> np.ndarray:
    """[2 h + 1 x bins] the first rows of the orthonormal real Fourier basis over the bins orientations: the
    constant, then cos and sin of harmonic n = 1..h (n whole periods over 180 deg)."""
    angle = 2 * np.pi * np.arange(bins) / bins
    rows = [np.full(bins, 1 / np.sqrt(bins))]
    for n in range(1, harmonics + 1):
        rows += [np.sqrt(2 / bins) * np.cos(n * angle), np.sqrt(2 / bins) * np.sin(n * angle)]
    return _read_only(np.stack(rows).astype(np.float32))


@functools.cache
def _channel_transform(bins: int, harmonics: int) -> np.ndarray:
    """[K x bins] orientation responses -> the planes `cfog` blurs: the [1 2 1] mix (K = bins) for 0 harmonics,
    else the first 2 h + 1 Fourier components of the mixed channels."""
    if harmonics == 0:
        return _orientation_mix(bins)
    return _read_only(_fourier_rows(bins, harmonics) @ _orientation_mix(bins))


def _read_only(array: np.ndarray) -> np.ndarray:
    """The array, frozen: the cached constants above are shared by every call."""
    array.setflags(write=False)
    return array


class DenseVerifier:
    """Holds image 0's channels; `score(H)` = masked ZNCC of image 1 warped into image 0 by H."""

    def __init__(self, image0: np.ndarray, image1: np.ndarray, config: VerifyConfig | None = None) -> None:
        self.config = config or VerifyConfig()
        self.config.validate()
        g0, self._g1 = to_gray(image0), to_gray(image1)
        self._scale = self.config.side / max(g0.shape)
        small = cv2.resize(g0, None, fx=self._scale, fy=self._scale, interpolation=cv2.INTER_AREA)
        self._shape = small.shape
        self._cfog = functools.partial(
            cfog, sigma_px=self.config.sigma_px, bins=self.config.bins, harmonics=self.config.harmonics
        )
        self._channels0 = self._cfog(small)
        flat0 = self._channels0.reshape(len(self._channels0), -1)
        self._power0 = np.einsum("kp,kp->p", flat0, flat0)  # [h*w] squared channel norm of image 0
        # A uint8 mask source: a quarter of the float image's memory for the nearest-neighbour warp and the erosion
        # (a 256 px score 0.91-0.94x, a 128 px one 0.82-0.97x, 2 cores; the same 0/1 mask, so the same scores).
        self._ones1 = np.ones(self._g1.shape, np.uint8)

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
        count = float(cv2.countNonZero(mask))
        if count < self.config.min_overlap * h * w:
            return -1.0
        planes = len(self._channels0)
        inside = mask.reshape(-1).astype(np.float32)
        c0 = self._channels0.reshape(planes, -1)
        c1 = self._cfog(warped).reshape(planes, -1)
        # Masked ZNCC from the per-pixel channel products and the masked channel sums: no [bins x h*w]
        # temporary is formed (a third of the score's time at 256 px went to forming and summing them).
        s0, s1 = (c0 @ inside).astype(np.float64), (c1 @ inside).astype(np.float64)
        ab = float(inside @ np.einsum("kp,kp->p", c0, c1)) - float(s0 @ s1) / count
        aa = float(inside @ self._power0) - float(s0 @ s0) / count
        bb = float(inside @ np.einsum("kp,kp->p", c1, c1)) - float(s1 @ s1) / count
        return ab / float(np.sqrt(max(aa * bb, 0.0) + 1e-12))
