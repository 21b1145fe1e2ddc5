"""Loss terms: depth (L1 on ray termination), Eikonal (paper 000 eq. 8), Chamfer (paper 004 eq. 11)."""

from __future__ import annotations

import torch


def depth_loss(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean |pred - target| over rays where mask [R] holds (0 when none do)."""
    if not bool(mask.any()):
        return pred.sum() * 0.0
    return (pred[mask] - target[mask]).abs().mean()


def eikonal_loss(field, surface_points: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """(|grad phi| - 1)^2 at points near the surface [N x 3] plus as many uniform in the box."""
    aabb = field.aabb
    uniform = aabb[0] + torch.rand(surface_points.shape[0], 3, generator=generator) * (aabb[1] - aabb[0])
    pts = torch.cat([surface_points.detach(), uniform])
    _, grad = field.sdf_with_gradient(pts)
    return ((grad.norm(dim=-1) - 1.0) ** 2).mean()


def chamfer_loss(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Symmetric Chamfer-L1 between point sets [N x 3] and [M x 3] (0 if either is empty)."""
    if a.shape[0] == 0 or b.shape[0] == 0:
        return (a.sum() + b.sum()) * 0.0
    d = torch.cdist(a, b)
    return 0.5 * (d.min(dim=1).values.mean() + d.min(dim=0).values.mean())
