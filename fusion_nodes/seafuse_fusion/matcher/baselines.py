"""Classical baselines measured in the same benchmark run: SIFT / ORB + ratio test + USAC MAGSAC."""

from __future__ import annotations

import time

import cv2
import numpy as np

from .data import to_gray
from .geometry import estimate_homography
from .result import MatchResult


class ClassicalMatcher:
    """`match(image0, image1)` with OpenCV features (2000 per image, ratio 0.8, MAGSAC 3 px)."""

    def __init__(self, kind: str = "sift", *, features: int = 2000, ratio: float = 0.8, threshold_px: float = 3.0):
        if kind == "sift":
            self.detector, norm = cv2.SIFT_create(nfeatures=features), cv2.NORM_L2
        elif kind == "orb":
            self.detector, norm = cv2.ORB_create(nfeatures=features), cv2.NORM_HAMMING
        else:
            raise ValueError(f"unknown classical matcher {kind!r} (sift or orb)")
        self.kind = kind
        self.matcher = cv2.BFMatcher(norm)
        self.ratio = ratio
        self.threshold_px = threshold_px

    def match(self, image0: np.ndarray, image1: np.ndarray) -> MatchResult:
        start = time.perf_counter()
        g0, g1 = ((to_gray(im) * 255).astype(np.uint8) for im in (image0, image1))
        kp0, d0 = self.detector.detectAndCompute(g0, None)
        kp1, d1 = self.detector.detectAndCompute(g1, None)
        p0, p1 = np.zeros((0, 2)), np.zeros((0, 2))
        if d0 is not None and d1 is not None and len(kp0) >= 2 and len(kp1) >= 2:
            pairs = [m for m in self.matcher.knnMatch(d0, d1, k=2) if len(m) == 2]
            good = [m for m, n in pairs if m.distance < self.ratio * n.distance]
            p0 = np.array([kp0[m.queryIdx].pt for m in good]).reshape(-1, 2)
            p1 = np.array([kp1[m.trainIdx].pt for m in good]).reshape(-1, 2)
        fit = estimate_homography(p0, p1, size0=(g0.shape[1], g0.shape[0]), threshold_px=self.threshold_px)
        ms = (time.perf_counter() - start) * 1e3
        return MatchResult(
            p0.astype(np.float32), p1.astype(np.float32), np.ones(len(p0), np.float32), fit, rotation_deg=0.0, ms=ms
        )
