"""Radar centre refinement of small-object boxes (a post-processing step after NMS).

The network sees the radar only through the BEV-Point raster: 1 m cells blurred by the 5 x 5
Gaussian diffusion (sigma 1.5 cells), so its box centres of a 1 m buoy keep about half a metre of
error while IoU >= 0.5 on a 1 x 1 m footprint needs less than 0.33 m. The radar points themselves are better than that: every point within
`radar_refine_radius_m` of a box of a refined class moves the box centre to their centroid, pushed
`radar_refine_offset_m` away from the radar along the line of sight, because the returns come from
the near surface of the object.

Points weaker than `radar_refine_min_rcs_dbsm` are left out: sea clutter near a buoy would pull its
centre off (clutter returns are about 18 dB weaker than a buoy's in the simulator). A box with no
strong return in reach ranks lower (`radar_refine_miss_score_scale`): it is either clutter or keeps
the network's imprecise centre.

Uses only the nominal radar mounting position (`radar_position_m`, the translation the network was
trained with), not a calibrated extrinsic.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from seafuse_fusion.detector.config import PostConfig
from seafuse_fusion.detector.types import Boxes


def refine_centers_with_radar(
    boxes: Boxes, radar_points: np.ndarray, post: PostConfig, classes: tuple[str, ...]
) -> Boxes:
    """Boxes with the centres of the refined classes moved onto their radar returns.

    Args:
        boxes: detections in base_link (N boxes).
        radar_points: [P x >=2] radar points (x, y, ...) in the radar frame, with the rcs (dBsm) in
            column 4 when there are 5 columns (x, y, z, doppler, rcs); non-finite rows ignored.
        post: decoding config (refined classes, radius, offset, RCS gate, nominal radar position).
        classes: the detector's class labels (class_id indexes them).

    Returns:
        A new Boxes. Boxes of other classes are unchanged; a refined-class box without a strong return
        in reach keeps its centre and its score is scaled by `radar_refine_miss_score_scale` (its centre
        is the network's, which misses a buoy by about half a metre). Without radar (None or an empty
        cloud: the camera-only mode) nothing changes.
    """
    refined_ids = [classes.index(name) for name in post.radar_refine_classes if name in classes]
    if len(boxes) == 0 or radar_points is None or len(radar_points) == 0 or not refined_ids:
        return boxes
    radar_xy = np.asarray(post.radar_position_m, np.float64)
    points = np.asarray(radar_points, np.float64)
    strong = points[:, 4] >= post.radar_refine_min_rcs_dbsm if points.shape[1] > 4 else True  # NaN rcs: out
    pts = points[:, :2][strong & np.isfinite(points[:, :2]).all(axis=1)] + radar_xy
    candidates = np.nonzero(np.isin(boxes.class_id, refined_ids))[0]
    if len(candidates) == 0:
        return boxes
    centers, score = boxes.centers.copy(), boxes.score.copy()
    # [C x P] distances from every candidate centre to every radar point, metres.
    dist = np.linalg.norm(centers[candidates, None, :2] - pts[None], axis=2)
    near = dist < post.radar_refine_radius_m
    counts = near.sum(axis=1)
    has_points = counts > 0
    centroids = (near.astype(np.float64) @ pts)[has_points] / counts[has_points, None]
    # The line of sight starts at the radar, not at base_link.
    ray = centroids - radar_xy
    ray /= np.maximum(np.linalg.norm(ray, axis=1, keepdims=True), 1e-6)
    centers[candidates[has_points], :2] = centroids + post.radar_refine_offset_m * ray
    score[candidates[~has_points]] *= post.radar_refine_miss_score_scale
    return dataclasses.replace(boxes, centers=centers.astype(boxes.centers.dtype), score=score)
