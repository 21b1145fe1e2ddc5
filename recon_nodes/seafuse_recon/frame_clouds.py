"""Measured point clouds of the training frames, for the consecutive-frame Chamfer loss (paper 004 eq. 11).

Paper 004 back-projects each frame's (undistorted) depth map into a cloud and minimises the Chamfer
distance between consecutive frames' clouds moved by their current poses, which ties the poses to
measured geometry rather than to the field's own rendering. Here the depth is LiDAR projected into
the camera, so no undistortion (alpha = 1, beta = 0) is needed. The clouds stay in the camera frame
(they move with the pose being refined); each point carries the normal of its neighbourhood, for the
point-to-plane form of the loss (`losses.plane_chamfer_loss`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial import cKDTree

from seafuse_recon.data import Frame, back_project

NORMAL_NEIGHBOURS = 8
"""Points in the PCA neighbourhood of a normal (LiDAR samples ~1.3 m apart on tidal_flat's ground)."""


@dataclass
class CameraCloud:
    """One frame's measured points and unit normals, camera frame (optical), metres."""

    points: torch.Tensor
    """[M x 3]"""
    normals: torch.Tensor
    """[M x 3], sign arbitrary (the loss uses |n . d|)."""


def estimate_normals(points: np.ndarray, k: int = NORMAL_NEIGHBOURS) -> np.ndarray:
    """Unit normals [M x 3]: the least-variance axis of each point's k nearest neighbours."""
    if len(points) < 3:
        return np.zeros_like(points)
    _, idx = cKDTree(points).query(points, k=min(k, len(points)))
    nbrs = points[idx]  # [M x k x 3]
    centred = nbrs - nbrs.mean(axis=1, keepdims=True)
    cov = np.einsum("mki,mkj->mij", centred, centred)
    _, vecs = np.linalg.eigh(cov)  # ascending eigenvalues
    return vecs[:, :, 0]


def camera_cloud(frame: Frame, *, max_points: int, seed: int = 0) -> CameraCloud | None:
    """The frame's measured cloud with normals, at most max_points (a fixed random subset), or None
    when it has fewer than NORMAL_NEIGHBOURS depth pixels."""
    points = back_project(frame)
    if len(points) < NORMAL_NEIGHBOURS:
        return None
    normals = estimate_normals(points)
    if len(points) > max_points:
        keep = np.random.default_rng(seed).choice(len(points), max_points, replace=False)
        points, normals = points[keep], normals[keep]
    return CameraCloud(torch.tensor(points, dtype=torch.float32), torch.tensor(normals, dtype=torch.float32))
