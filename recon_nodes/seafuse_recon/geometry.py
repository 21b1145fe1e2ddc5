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


def project_points(points: np.ndarray, intrinsics, c2w: np.ndarray, width: int, height: int):
    """World points [N x 3] into a camera (intrinsics fx fy cx cy, camera-to-world [4 x 4], OpenCV axes) ->
    (camera-frame points [N x 3], pixel u [N], v [N] (not finite behind the camera), inside [N] bool: in front
    of the camera and within its width x height image)."""
    fx, fy, cx, cy = intrinsics
    c2w = np.asarray(c2w)
    cam = (points - c2w[:3, 3]) @ c2w[:3, :3]
    z = cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u, v = cam[:, 0] / z * fx + cx, cam[:, 1] / z * fy + cy
    inside = (z > 0) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
    return cam, u, v, inside


def in_free_space(points: np.ndarray, views: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> np.ndarray:
    """[N] bool: the world point [N x 3] lies on some view's free ray, nearer than the range found empty there.

    views: (intrinsics fx fy cx cy, camera-to-world [4 x 4] with OpenCV axes, free range [H x W] in metres
    along the ray, 0 = unknown), e.g. frames with `Frame.free_range`.
    """
    free = np.zeros(len(points), dtype=bool)
    for intrinsics, c2w, free_range in views:
        cam, u, v, inside = project_points(points, intrinsics, c2w, free_range.shape[1], free_range.shape[0])
        idx = np.flatnonzero(inside)
        reach = free_range[v[idx].astype(np.int64), u[idx].astype(np.int64)]
        free[idx[np.linalg.norm(cam[idx], axis=1) < reach]] = True
    return free


def lidar_in_camera(xyz: np.ndarray, t_cam_lidar: np.ndarray, k: np.ndarray, width: int, height: int, *,
                    c2w: np.ndarray, beams: LidarBeams | None) -> tuple[np.ndarray, np.ndarray | None]:  # fmt: skip
    """A LiDAR scan xyz [N x 3] (LiDAR frame) seen from the camera (t_cam_lidar: LiDAR -> camera, 4 x 4; c2w the
    camera's pose, for the horizon) -> (sparse z-depth [H x W], `free_ray_range` or None without beams)."""
    pts = xyz @ t_cam_lidar[:3, :3].T + t_cam_lidar[:3, 3]
    depth = project_depth(pts, k, width, height)
    if beams is None:
        return depth, None
    free_range = free_ray_range(pts, k, width, height, beams=beams, up_cam=c2w[2, :3],
                                lidar_from_cam=t_cam_lidar[:3, :3].T)  # fmt: skip
    return depth, free_range
