"""Cloud preprocessing (paper 002, Sec. 3): validity filter, voxel down-sampling, statistical
outlier removal and normal estimation, on Open3D."""

from __future__ import annotations

import numpy as np
import open3d as o3d

from seafuse_fusion.icp.config import PreprocessConfig


class CloudError(ValueError):
    """A cloud cannot be registered: empty, non-finite, too few points after preprocessing."""


def finite_points(xyz: np.ndarray) -> np.ndarray:
    """[N x 3] -> [M x 3] float64 with non-finite rows removed; raises CloudError on a bad shape."""
    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise CloudError(f"points must be [N x 3], got shape {xyz.shape}")
    finite = np.isfinite(xyz)
    return xyz if finite.all() else xyz[finite.all(axis=1)]  # no copy in the common all-finite case


def to_o3d(xyz: np.ndarray) -> o3d.geometry.PointCloud:
    """[N x 3] float64 -> Open3D legacy point cloud."""
    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(xyz, dtype=np.float64)))


def estimate_normals(cloud: o3d.geometry.PointCloud, *, radius: float, max_nn: int) -> None:
    """Estimate unit normals in place (hybrid radius / KNN search)."""
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=max_nn))


def downsample(
    xyz: np.ndarray, config: PreprocessConfig, *, voxel_size: float | None = None, normals: bool = True
) -> o3d.geometry.PointCloud:
    """Finite filter -> voxel grid -> statistical outlier removal -> normals.

    Outliers are removed after the voxel grid: on the reduced cloud the neighbour statistics are
    as informative (dense speckle collapses into few voxels anyway) and ten times cheaper.
    """
    xyz = finite_points(xyz)
    if xyz.shape[0] < config.min_points:
        raise CloudError(f"cloud has {xyz.shape[0]} valid points, need at least {config.min_points}")
    voxel = config.voxel_size if voxel_size is None else voxel_size
    cloud = to_o3d(xyz).voxel_down_sample(voxel)
    if config.remove_outliers and len(cloud.points) > config.outlier_neighbors:
        cloud, _ = cloud.remove_statistical_outlier(config.outlier_neighbors, config.outlier_std_ratio)
    if len(cloud.points) < config.min_points:
        raise CloudError(f"cloud has {len(cloud.points)} points after preprocessing, need {config.min_points}")
    if not normals:
        return cloud
    scale = voxel / config.voxel_size
    estimate_normals(cloud, radius=config.normal_radius * max(scale, 1.0), max_nn=config.normal_max_nn)
    return cloud
