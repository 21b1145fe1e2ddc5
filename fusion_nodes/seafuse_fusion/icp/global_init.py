"""Global initialisation without a usable prior: FPFH features on a coarse cloud matched by Fast
Global Registration or RANSAC (Open3D), plus the centroid initialisation of paper 002."""

from __future__ import annotations

import numpy as np
import open3d as o3d

from seafuse_fusion.icp import se3
from seafuse_fusion.icp.config import GlobalInitConfig

_reg = o3d.pipelines.registration


def centroid_init(source: np.ndarray, target: np.ndarray, rotation: np.ndarray | None = None) -> np.ndarray:
    """4x4 that applies `rotation` (default identity) and moves the source centroid onto the target's."""
    out = np.eye(4)
    out[:3, :3] = np.eye(3) if rotation is None else rotation
    out[:3, 3] = target.mean(axis=0) - out[:3, :3] @ source.mean(axis=0)
    return out


def fpfh(cloud: o3d.geometry.PointCloud, radius: float):
    """FPFH features [33 x N] of a cloud that already has normals."""
    return _reg.compute_fpfh_feature(cloud, o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=100))


def nearest_rows(queries: np.ndarray, data: np.ndarray, *, chunk: int = 2048) -> np.ndarray:
    """Index [N] of the nearest row of data [M x D] for each row of queries [N x D] (Euclidean).

    Brute force |q|^2 - 2 q.d + |d|^2 by matrix products in query chunks (|q|^2 is constant per
    row and dropped): in FPFH's 33 dimensions this beats a KD-tree for a few thousand points."""
    data_sq = np.einsum("ij,ij->i", data, data)
    out = np.empty(len(queries), dtype=np.int64)
    for lo in range(0, len(queries), chunk):
        out[lo : lo + chunk] = np.argmin(data_sq[None, :] - 2.0 * queries[lo : lo + chunk] @ data.T, axis=1)
    return out


def mutual_matches(source_features, target_features) -> np.ndarray:
    """[K x 2] (source, target) index pairs that are each other's nearest neighbour in FPFH space:
    the correspondences FGR's own feature matching builds."""
    src = np.asarray(source_features.data, dtype=np.float64).T
    tgt = np.asarray(target_features.data, dtype=np.float64).T
    if len(src) == 0 or len(tgt) == 0:
        return np.zeros((0, 2), dtype=np.int32)
    to_target, to_source = nearest_rows(src, tgt), nearest_rows(tgt, src)
    mutual = np.flatnonzero(to_source[to_target] == np.arange(len(src)))
    return np.stack([mutual, to_target[mutual]], axis=1).astype(np.int32)


def global_align(source, source_features, target, target_features, config: GlobalInitConfig) -> np.ndarray:
    """4x4 source -> target from feature correspondences (coarse clouds with their FPFH)."""
    o3d.utility.random.seed(config.seed)
    dist = config.max_correspondence_distance
    if config.method == "fgr":
        matches = o3d.utility.Vector2iVector(mutual_matches(source_features, target_features))
        option = _reg.FastGlobalRegistrationOption(maximum_correspondence_distance=dist)
        result = _reg.registration_fgr_based_on_correspondence(source, target, matches, option)
    else:
        checkers = [_reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), _reg.CorrespondenceCheckerBasedOnDistance(dist)]
        result = _reg.registration_ransac_based_on_feature_matching(
            source,
            target,
            source_features,
            target_features,
            True,
            dist,
            _reg.TransformationEstimationPointToPoint(False),
            3,
            checkers,
            _reg.RANSACConvergenceCriteria(config.ransac_iterations, 0.999),
        )
    transform = np.asarray(result.transformation, dtype=np.float64)
    return transform if np.isfinite(transform).all() else se3.translation(np.zeros(3))
