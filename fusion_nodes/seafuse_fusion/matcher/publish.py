"""What the matcher node publishes for one camera / ambient pair, without ROS: the node, the bag evaluation and
the bench call `match_for_publication`, so they score exactly what the node sends."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .geometry import FitStatus, HomographyResult
from .panorama import PanoramaConfig, PanoramaView
from .pipeline import CrossModalPipeline
from .result import MatchResult
from .tracking import FitTracker

PANORAMA_STATUS = 4
"""seafuse_msgs/Homography STATUS_PANORAMA: image 1 is a panorama, no homography maps image 0 into it."""


@dataclass
class Published:
    """One pair's publication and how it was found."""

    kpts0: np.ndarray
    """[N x 2] camera pixels."""
    kpts1: np.ndarray
    """[N x 2] ambient pixels as published (of the whole panorama for a panorama)."""
    scores: np.ndarray
    """[N] confidence in [0, 1]."""
    inliers: np.ndarray
    """[N] bool: the match agrees with the published fit."""
    status: int
    """seafuse_msgs/Homography status: a FitStatus, or PANORAMA_STATUS."""
    H: np.ndarray | None
    """[3 x 3] published camera -> ambient homography; None when status is not OK."""
    result: MatchResult
    """The matcher's result on the matched pair (the camera image against `image1`)."""
    image1: np.ndarray
    """The ambient image as matched: the ambient image, or the pinhole view of a panorama."""
    kpts1_matched: np.ndarray
    """[N x 2] the correspondences' pixels in `image1` (= kpts1 for a pinhole ambient image)."""
    ms: float
    """Wall time of the pair, milliseconds."""
    searched: bool
    """A full search ran for this pair."""
    stage_ms: dict[str, float]
    """The pair's wall time per stage (`stages.STAGES`), milliseconds."""


def match_for_publication(
    matcher: FitTracker | CrossModalPipeline,
    camera: np.ndarray,
    ambient: np.ndarray,
    panorama: PanoramaConfig,
    *,
    lidar_points: np.ndarray | None = None,
) -> Published:
    """Match a pair as the node does: `matcher` a FitTracker (tracking) or a CrossModalPipeline (every pair on its
    own). A pinhole ambient image is matched; a panorama is not: its correspondences are the guessed camera's
    projection (panorama.py says why), at the range of the panorama's LiDAR scan `lidar_points` [M x 3] (LiDAR
    frame, m) where it is given, else at infinite range."""
    if panorama.is_panoramic(ambient.shape):
        return _panorama_publication(camera, ambient, panorama, lidar_points)
    if isinstance(matcher, FitTracker):
        match = matcher.match(camera, ambient)
        res, ms, searched, stages = match.result, match.ms, match.searched, match.stage_ms
    else:
        res = matcher.match(camera, ambient)
        ms, searched, stages = res.ms, True, res.stage_ms
    fit = res.homography
    H = fit.H if fit.status == FitStatus.OK else None
    kpts1 = np.asarray(res.kpts1, np.float32).reshape(-1, 2)
    return Published(np.asarray(res.kpts0, np.float32).reshape(-1, 2), kpts1, np.asarray(res.scores, np.float32),
                     np.asarray(fit.inliers, bool), int(fit.status), H, res, ambient, kpts1, ms, searched, stages)  # fmt: skip


def _panorama_publication(
    camera: np.ndarray, ambient: np.ndarray, panorama: PanoramaConfig, lidar_points: np.ndarray | None
) -> Published:
    """The guessed camera's projection of a grid of camera pixels into the panorama (`PanoramaView`: at the
    LiDAR's range with a scan, source "lidar_range", else at infinite range, source "nominal"), with the view it
    was projected through as the matched image."""
    start = time.perf_counter()
    view = PanoramaView(panorama, camera_size=camera.shape[1::-1], panorama_size=ambient.shape[1::-1])
    image1 = view.render(ambient)
    if lidar_points is None:
        source, (grid, on_panorama) = "nominal", view.nominal_correspondences()
    else:
        source, (grid, on_panorama) = "lidar_range", view.ranged_correspondences(lidar_points)
    kpts0, kpts1 = grid.astype(np.float32), on_panorama.astype(np.float32)
    count = len(kpts0)
    fit = HomographyResult(np.eye(3), FitStatus.OK, np.ones(count, bool), reprojection_rmse_px=float("nan"))
    in_view = view.from_panorama(kpts1).astype(np.float32)  # where the rendered view shows them (the overlay)
    result = MatchResult(kpts0, in_view, np.ones(count, np.float32), fit, source=source, model="nominal")
    result.ms = (time.perf_counter() - start) * 1e3
    return Published(kpts0, kpts1, result.scores, fit.inliers, PANORAMA_STATUS, None, result, image1, in_view,
                     result.ms, False, {})  # fmt: skip
