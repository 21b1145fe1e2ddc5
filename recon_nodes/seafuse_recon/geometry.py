"""Small geometry helpers shared by the bag loader and the session (NumPy only)."""

from __future__ import annotations

import numpy as np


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
