"""Pinhole rays, SE(3) helpers and ray/box intersection.

Camera poses are camera-to-world 4x4 in the ROS optical convention (x right, y down, z forward),
the same as camera_optical in docs/topics.md; OpenGL poses of transforms.json are converted on load.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

# OpenGL camera (x right, y up, z backward) -> optical camera (x right, y down, z forward).
GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass
class RayBundle:
    """A batch of rays in the world frame."""

    origins: torch.Tensor
    """[R x 3] ray origins, metres."""
    directions: torch.Tensor
    """[R x 3] unit directions."""
    image_idx: torch.Tensor
    """[R] index of the source image (appearance embedding, pose correction), long."""
    radius: torch.Tensor
    """[R] cone radius per metre along the ray (mip-NeRF pixel footprint)."""
    near: torch.Tensor | None = None
    """[R] near bound, metres (set by `clip_to_box`)."""
    far: torch.Tensor | None = None
    """[R] far bound, metres."""

    def __len__(self) -> int:
        return int(self.origins.shape[0])


def pixel_directions(k: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
    """Intrinsics [R x 4] (fx, fy, cx, cy), pixel coordinates [R x 2] (u, v) -> camera-frame
    directions [R x 3] with z = 1 (so a z-depth d is reached at t = d * |dir|)."""
    x = (uv[:, 0] - k[:, 2]) / k[:, 0]
    y = (uv[:, 1] - k[:, 3]) / k[:, 1]
    return torch.stack([x, y, torch.ones_like(x)], dim=-1)


def ray_lengths(k: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
    """Ray distance per unit of z-depth [R] at pixels uv [R x 2] of intrinsics k [R x 4] (|dir| of
    `pixel_directions`): a z-depth d lies d * ray_lengths along the unit ray."""
    return pixel_directions(k, uv).norm(dim=-1)


def generate_rays(k: torch.Tensor, c2w: torch.Tensor, uv: torch.Tensor, image_idx: torch.Tensor) -> RayBundle:
    """Intrinsics [R x 4], camera-to-world [R x 4 x 4], pixel centres [R x 2], image idx [R] -> rays."""
    d_cam = pixel_directions(k, uv)
    d = torch.einsum("rij,rj->ri", c2w[:, :3, :3], d_cam)
    norm = d.norm(dim=-1, keepdim=True)
    # mip-NeRF: radius of the pixel footprint at unit distance = pixel width * 2 / sqrt(12).
    radius = (2.0 / np.sqrt(12.0)) / k[:, 0] / norm[:, 0]
    return RayBundle(origins=c2w[:, :3, 3], directions=d / norm, image_idx=image_idx, radius=radius)


def clip_to_box(rays: RayBundle, aabb: torch.Tensor, *, min_near: float = 0.05) -> RayBundle:
    """Set near/far to the ray's intersection with the box [2 x 3] (slab method)."""
    inv = 1.0 / torch.where(rays.directions.abs() < 1e-9, torch.full_like(rays.directions, 1e-9), rays.directions)
    t0 = (aabb[0][None] - rays.origins) * inv
    t1 = (aabb[1][None] - rays.origins) * inv
    near = torch.minimum(t0, t1).amax(dim=-1).clamp(min=min_near)
    far = torch.maximum(t0, t1).amin(dim=-1)
    far = torch.maximum(far, near + 1e-3)
    rays.near, rays.far = near, far
    return rays


def skew(v: torch.Tensor) -> torch.Tensor:
    """[N x 3] -> [N x 3 x 3] cross-product matrices."""
    z = torch.zeros_like(v[:, 0])
    return torch.stack([z, -v[:, 2], v[:, 1], v[:, 2], z, -v[:, 0], -v[:, 1], v[:, 0], z], dim=-1).reshape(-1, 3, 3)


def se3_exp(xi: torch.Tensor) -> torch.Tensor:
    """Twists [N x 6] (rho, phi) -> [N x 4 x 4] rigid transforms (differentiable, safe at 0)."""
    rho, phi = xi[:, :3], xi[:, 3:]
    theta2 = (phi * phi).sum(-1, keepdim=True)[..., None]  # [N x 1 x 1]
    theta = torch.sqrt(theta2 + 1e-12)
    small = theta2 < 1e-8
    a = torch.where(small, 1 - theta2 / 6, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24, (1 - torch.cos(theta)) / (theta2 + 1e-12))
    c = torch.where(small, 1 / 6 - theta2 / 120, (theta - torch.sin(theta)) / (theta2 * theta + 1e-12))
    w = skew(phi)
    eye = torch.eye(3, dtype=xi.dtype, device=xi.device)[None]
    rot = eye + a * w + b * (w @ w)
    v = eye + b * w + c * (w @ w)
    out = torch.eye(4, dtype=xi.dtype, device=xi.device).repeat(xi.shape[0], 1, 1)
    out[:, :3, :3] = rot
    out[:, :3, 3] = (v @ rho[..., None])[..., 0]
    return out


def relative_pose_error(est: np.ndarray, gt: np.ndarray) -> tuple[float, float]:
    """Mean RPE between consecutive poses [N x 4 x 4]: (rotation deg, translation m)."""
    if len(est) < 2:
        return float("nan"), float("nan")
    rot, trans = [], []
    for i in range(len(est) - 1):
        d_est = np.linalg.inv(est[i]) @ est[i + 1]
        d_gt = np.linalg.inv(gt[i]) @ gt[i + 1]
        err = np.linalg.inv(d_gt) @ d_est
        cos = np.clip((np.trace(err[:3, :3]) - 1) / 2, -1.0, 1.0)
        rot.append(np.degrees(np.arccos(cos)))
        trans.append(np.linalg.norm(err[:3, 3]))
    return float(np.mean(rot)), float(np.mean(trans))
