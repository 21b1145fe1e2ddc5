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


def global_align(source, source_features, target, target_features, config: GlobalInitConfig) -> np.ndarray:
    """4x4 source -> target from feature correspondences (coarse clouds with their FPFH)."""
    o3d.utility.random.seed(config.seed)
    dist = config.max_correspondence_distance
    if config.method == "fgr":
        option = _reg.FastGlobalRegistrationOption(maximum_correspondence_distance=dist)
        result = _reg.registration_fgr_based_on_feature_matching(
            source, target, source_features, target_features, option
        )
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
