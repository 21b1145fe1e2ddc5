"""Small geometry helpers shared by the bag loader, the session and the exporter (NumPy and SciPy)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from seafuse_common.sensors import LidarBeams


def project_depth(points_cam: np.ndarray, k: np.ndarray, width: int, height: int) -> np.ndarray:
    """Camera-frame points [N x 3] -> sparse z-depth image [H x W] (nearest point per pixel, 0 = none)."""
    z = points_cam[:, 2]
    ok = z > 0.1
    fx, fy, cx, cy = k
    u = np.floor(points_cam[ok, 0] / z[ok] * fx + cx).astype(np.int64)
    v = np.floor(points_cam[ok, 1] / z[ok] * fy + cy).astype(np.int64)
    zz = z[ok]
    inside = (u >= 0) & (u < width) & (v >= 0) & (v < height)
    depth = np.full(height * width, np.inf)
    np.minimum.at(depth, v[inside] * width + u[inside], zz[inside])
    depth[~np.isfinite(depth)] = 0.0
    return depth.reshape(height, width).astype(np.float32)


def free_ray_range(points_cam: np.ndarray, k: np.ndarray, width: int, height: int, *, beams: LidarBeams,
                   lidar_from_cam: np.ndarray, up_cam: np.ndarray, min_elevation_deg: float = 1.0) -> np.ndarray:  # fmt: skip
    """[H x W] float32: beams.max_range_m where the LiDAR swept the pixel's ray and nothing returned, else 0.

    A pixel's ray is free when it lies inside the beams' elevations (lidar_from_cam: the 3 x 3 rotation camera ->
    LiDAR), no return (points_cam [N x 3], camera frame) lies within beams.gap_deg of it, and it points at least
    min_elevation_deg above the horizon (up_cam: the world's up in the camera frame). The last condition is why:
    specular water drops most of its returns, so a missing return below the horizon is no evidence of free space.
    """
    fx, fy, cx, cy = k
    v, u = np.mgrid[0:height, 0:width]
    rays = np.stack([(u + 0.5 - cx) / fx, (v + 0.5 - cy) / fy, np.ones((height, width))], -1).reshape(-1, 3)
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    beam_elevation = np.degrees(np.arcsin(np.clip(rays @ np.asarray(lidar_from_cam)[2], -1.0, 1.0)))
    up = np.asarray(up_cam, np.float64) / np.linalg.norm(up_cam)
    free = (beam_elevation >= beams.vfov_deg[0]) & (beam_elevation <= beams.vfov_deg[1])
    free &= rays @ up >= np.sin(np.radians(min_elevation_deg))
    returns = points_cam[np.linalg.norm(points_cam, axis=1) > 0]
    if len(returns) and free.any():
        chord = 2.0 * np.sin(np.radians(beams.gap_deg) / 2.0)
        tree = cKDTree(returns / np.linalg.norm(returns, axis=1, keepdims=True))
        nearest, _ = tree.query(rays[free], distance_upper_bound=chord)
        free[np.flatnonzero(free)[np.isfinite(nearest)]] = False
    return np.where(free, np.float32(beams.max_range_m), np.float32(0.0)).reshape(height, width)


def in_free_space(points: np.ndarray, views: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> np.ndarray:
    """[N] bool: the world point [N x 3] lies on some view's free ray, nearer than the range found empty there.

    views: (intrinsics fx fy cx cy, camera-to-world [4 x 4] with OpenCV axes, free range [H x W] in metres
    along the ray, 0 = unknown), e.g. frames with `Frame.free_range`.
    """
    free = np.zeros(len(points), dtype=bool)
    for (fx, fy, cx, cy), c2w, free_range in views:
        height, width = free_range.shape
        cam = (points - c2w[:3, 3]) @ c2w[:3, :3]
        z = cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u, v = np.floor(cam[:, 0] / z * fx + cx), np.floor(cam[:, 1] / z * fy + cy)
        inside = (z > 0) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
        idx = np.flatnonzero(inside)
        reach = free_range[v[idx].astype(np.int64), u[idx].astype(np.int64)]
        free[idx[np.linalg.norm(cam[idx], axis=1) < reach]] = True
    return free
