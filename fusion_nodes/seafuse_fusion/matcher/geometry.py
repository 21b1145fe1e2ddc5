"""Robust homography estimation (USAC MAGSAC) and the PCK grid protocol of paper 000 Sec. 4.2."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import cv2
import numpy as np


class FitStatus(IntEnum):
    """Mirrors seafuse_msgs/Homography STATUS_* constants."""

    OK = 0
    TOO_FEW_MATCHES = 1
    DEGENERATE = 2
    FAILED = 3


@dataclass
class HomographyResult:
    """Result of a robust fit mapping image-0 pixels to image-1 pixels (p1 ~ H p0)."""

    H: np.ndarray
    """[3 x 3] homography, h[2, 2] = 1 when status is OK (identity otherwise)."""
    status: FitStatus
    inliers: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    """[N] inlier mask over the matches given to the estimator."""
    reprojection_rmse_px: float = 0.0
    """RMS transfer error of the inliers in image 1, pixels."""

    @property
    def num_matches(self) -> int:
        return int(self.inliers.size)

    @property
    def num_inliers(self) -> int:
        return int(self.inliers.sum())

    @property
    def inlier_ratio(self) -> float:
        return self.num_inliers / self.num_matches if self.num_matches else 0.0


def warp_points(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply a homography to points [N x 2] -> [N x 2]."""
    pts = np.asarray(pts, np.float64).reshape(-1, 2)
    hom = np.concatenate([pts, np.ones((len(pts), 1))], axis=1) @ np.asarray(H, np.float64).T
    w = hom[:, 2:3]
    w = np.where(np.abs(w) < 1e-12, 1e-12, w)
    return hom[:, :2] / w


def to_homography(mat: np.ndarray) -> np.ndarray:
    """2x3 affine or 3x3 homography -> [3 x 3] float64."""
    mat = np.asarray(mat, np.float64)
    if mat.shape == (2, 3):
        return np.vstack([mat, [0.0, 0.0, 1.0]])
    if mat.shape == (3, 3):
        return mat / mat[2, 2] if abs(mat[2, 2]) > 1e-12 else mat
    raise ValueError(f"expected a 2x3 affine or 3x3 homography, got shape {mat.shape}")


def is_degenerate(H: np.ndarray, size0: tuple[int, int], *, max_scale: float = 8.0) -> bool:
    """True for near-singular, orientation-flipping or extreme-scale fits.

    Checked on the corners of image 0 (size0 = (w, h)): the warped quadrilateral must stay
    convex with the same orientation, and its area ratio within [1/max_scale^2, max_scale^2].
    """
    if not np.all(np.isfinite(H)):
        return True
    w, h = size0
    corners = np.array([[0, 0], [w, 0], [w, h], [0, h]], np.float64)
    hom = np.concatenate([corners, np.ones((4, 1))], axis=1) @ H.T
    if np.any(hom[:, 2] <= 1e-9):
        return True  # the line at infinity crosses image 0
    quad = hom[:, :2] / hom[:, 2:3]
    edges = np.roll(quad, -1, axis=0) - quad
    cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    if not np.all(cross > 0):
        return True  # non-convex or mirrored (image corners keep their clockwise order under a valid H)
    area = 0.5 * abs(np.sum(quad[:, 0] * np.roll(quad[:, 1], -1) - np.roll(quad[:, 0], -1) * quad[:, 1]))
    ratio = area / float(w * h)
    return not (1.0 / max_scale**2 <= ratio <= max_scale**2)


def estimate_homography(
    kpts0: np.ndarray,
    kpts1: np.ndarray,
    *,
    size0: tuple[int, int],
    threshold_px: float = 3.0,
    min_matches: int = 8,
    min_inliers: int = 8,
    confidence: float = 0.999,
    max_iters: int = 2000,
    seed: int = 0,
) -> HomographyResult:
    """Fit p1 ~ H p0 with cv2.USAC_MAGSAC on matches [N x 2] / [N x 2]; never raises on bad data."""
    params = cv2.UsacParams()
    params.sampler = cv2.SAMPLING_UNIFORM
    params.score = cv2.SCORE_METHOD_MAGSAC
    params.loMethod = cv2.LOCAL_OPTIM_SIGMA
    params.threshold = float(threshold_px)
    params.confidence = float(confidence)
    params.maxIterations = int(max_iters)
    params.randomGeneratorState = int(seed)

    def solve(p0, p1):
        H, mask = cv2.findHomography(p0, p1, params)
        return (None, None) if H is None else (H / H[2, 2], mask)

    return _robust_fit(
        kpts0, kpts1, solve, size0=size0, min_matches=max(min_matches, 4), min_inliers=min_inliers, seed=seed
    )


def estimate_similarity(
    kpts0: np.ndarray,
    kpts1: np.ndarray,
    *,
    size0: tuple[int, int],
    threshold_px: float = 3.0,
    min_matches: int = 8,
    min_inliers: int = 8,
    confidence: float = 0.999,
    max_iters: int = 2000,
    seed: int = 0,
) -> HomographyResult:
    """Fit p1 ~ s R p0 + t (4 DOF) with RANSAC on matches [N x 2] / [N x 2]; never raises on bad data.

    A 2-point minimal sample instead of the homography's 4: at the 10-20 % inlier ratios of
    cross-modal matches the right model is drawn about 100x more often. Returned as a 3x3 homography.
    """

    def solve(p0, p1):
        M, mask = cv2.estimateAffinePartial2D(
            p0, p1, method=cv2.RANSAC, ransacReprojThreshold=float(threshold_px),
            maxIters=int(max_iters), confidence=float(confidence), refineIters=10,
        )  # fmt: skip
        return (None, None) if M is None else (np.vstack([M, [0.0, 0.0, 1.0]]), mask)

    return _robust_fit(
        kpts0, kpts1, solve, size0=size0, min_matches=max(min_matches, 2), min_inliers=min_inliers, seed=seed
    )


def _robust_fit(kpts0, kpts1, solve, *, size0, min_matches: int, min_inliers: int, seed: int) -> HomographyResult:
    """Shared frame of the robust fits: too few matches, seeded OpenCV RNG, failed solve, checks.

    solve(p0 [N x 2], p1 [N x 2]) -> (3x3 model, inlier mask) or (None, None); may raise cv2.error.
    """
    kpts0 = np.asarray(kpts0, np.float64).reshape(-1, 2)
    kpts1 = np.asarray(kpts1, np.float64).reshape(-1, 2)
    n = len(kpts0)
    if n < min_matches:
        return HomographyResult(np.eye(3), FitStatus.TOO_FEW_MATCHES, np.zeros(n, bool))
    cv2.setRNGSeed(seed)  # USAC and RANSAC draw their samples from OpenCV's RNG: fixed seed = repeatable fits
    try:
        H, mask = solve(kpts0, kpts1)
    except cv2.error:
        H, mask = None, None
    if H is None or mask is None:
        return HomographyResult(np.eye(3), FitStatus.DEGENERATE, np.zeros(n, bool))
    return _checked(H, mask.reshape(-1).astype(bool), kpts0, kpts1, size0, min_inliers)


def _checked(H, inliers, kpts0, kpts1, size0, min_inliers) -> HomographyResult:
    """Status of a fitted model: enough inliers, not degenerate; RMS transfer error of the inliers."""
    if inliers.sum() < min_inliers:
        return HomographyResult(np.eye(3), FitStatus.TOO_FEW_MATCHES, inliers)
    if is_degenerate(H, size0):
        return HomographyResult(np.eye(3), FitStatus.DEGENERATE, inliers)
    err = np.linalg.norm(warp_points(H, kpts0[inliers]) - kpts1[inliers], axis=1)
    return HomographyResult(H, FitStatus.OK, inliers, float(np.sqrt(np.mean(err**2))))


def grid_points(width: int, height: int, n: int = 20) -> np.ndarray:
    """[n*n x 2] regular grid over the interior of a width x height image (cell centres)."""
    xs = (np.arange(n) + 0.5) * width / n
    ys = (np.arange(n) + 0.5) * height / n
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def pck(
    H_pred: np.ndarray | None,
    H_gt: np.ndarray,
    *,
    size0: tuple[int, int],
    size1: tuple[int, int],
    thresholds: tuple[float, ...] = (0.01, 0.03, 0.05),
    grid: int = 20,
) -> dict[str, float]:
    """PCK in percent on the paper's grid protocol.

    A grid x grid lattice over image 0 (size0 = (w, h)) is warped by the predicted and the GT
    homography; a point is correct when the two warped positions are closer than t * image size,
    where image size = max(w1, h1) of image 1 (the target). A failed fit (None) scores 0.
    Returns {"pck1": .., "pck3": .., "pck5": .., "mean_err_px": ..} for the default thresholds.
    """
    keys = [f"pck{round(t * 100):d}" for t in thresholds]
    pts = grid_points(*size0, n=grid)
    if H_pred is None or not np.all(np.isfinite(H_pred)):
        return {**dict.fromkeys(keys, 0.0), "mean_err_px": float("inf")}
    err = np.linalg.norm(warp_points(H_pred, pts) - warp_points(to_homography(H_gt), pts), axis=1)
    size = float(max(size1))
    out = {k: float(100.0 * np.mean(err < t * size)) for k, t in zip(keys, thresholds)}
    out["mean_err_px"] = float(np.mean(err))
    return out
