"""Loss terms: depth (L1 on ray termination), SDF depth prior, Eikonal (paper 000 eq. 8), Chamfer (paper 004 eq. 11)."""

from __future__ import annotations

import torch


def depth_loss(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean |pred - target| over rays where mask [R] holds (0 when none do)."""
    if not bool(mask.any()):
        return pred.sum() * 0.0
    return (pred[mask] - target[mask]).abs().mean()


def sdf_depth_loss(field, origins: torch.Tensor, directions: torch.Tensor, hit_t: torch.Tensor,
                   generator: torch.Generator | None = None, *, free_space_weight: float = 0.0) -> torch.Tensor:  # fmt: skip
    """Measured depth as a direct constraint on the SDF (metres): rays [R x 3] that hit a surface at hit_t [R].

    The hit point lies on the zero level (|phi| -> 0), and a point a distance delta in front of it on the
    same ray is free space no farther than delta from that surface (0 < phi <= delta; the bound of
    iSDF). The rendered-depth loss alone only asks for the expected termination, which a zero level
    floating metres above the terrain still satisfies. delta = hit_t * u^2 puts most samples near
    the surface, where the bound is tight. With free_space_weight > 0 a second point per ray, uniform
    over the whole segment, gets the same bound with that weight: floaters metres in front of the
    surface (near the sensor) are otherwise almost never sampled. Samples outside the field's box
    are left out.
    """
    deltas = [hit_t * torch.rand(hit_t.shape, generator=generator) ** 2]
    if free_space_weight > 0:
        deltas.append(hit_t * torch.rand(hit_t.shape, generator=generator))
    hit = origins + hit_t[:, None] * directions
    pts = torch.cat([hit] + [hit - d[:, None] * directions for d in deltas])
    inside = ((pts >= field.aabb[0]) & (pts <= field.aabb[1])).all(-1)
    phi, _ = field.geometry(pts)
    n = hit_t.shape[0]
    terms = []
    if bool(inside[:n].any()):
        terms.append(phi[:n][inside[:n]].abs().mean())
    for k, (delta, weight) in enumerate(zip(deltas, (1.0, free_space_weight))):
        ok = inside[(k + 1) * n : (k + 2) * n]
        if bool(ok.any()):
            f, d = phi[(k + 1) * n : (k + 2) * n][ok], delta[ok]
            terms.append(weight * (torch.relu(-f) + torch.relu(f - d)).mean())
    return sum(terms) if terms else phi.sum() * 0.0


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


def plane_chamfer_loss(a: torch.Tensor, normals_a: torch.Tensor, b: torch.Tensor, normals_b: torch.Tensor,
                       *, outlier_factor: float = 3.0) -> torch.Tensor:  # fmt: skip
    """Symmetric point-to-plane Chamfer between clouds [N x 3] and [M x 3] with unit normals (metres).

    Each point's nearest neighbour in the other cloud is found in 3D; the residual is the distance to
    that neighbour's tangent plane, |n . (p - q)|, because two LiDAR scans sample different points of
    the same surface (paper 004's point-to-point form would also pull the samples onto each other).
    Pairs farther apart than outlier_factor x the median neighbour distance lie outside the overlap
    and are left out. 0 if either cloud is empty."""
    if a.shape[0] == 0 or b.shape[0] == 0:
        return (a.sum() + b.sum()) * 0.0
    d = torch.cdist(a.detach(), b.detach())
    terms = []
    for src, dst, dst_normals, dist in ((a, b, normals_b, d), (b, a, normals_a, d.T)):
        nn_dist, nn = dist.min(dim=1)
        keep = nn_dist <= outlier_factor * nn_dist.median()
        offset = src[keep] - dst[nn[keep]]
        terms.append((offset * dst_normals[nn[keep]]).sum(dim=1).abs().mean())
    return 0.5 * (terms[0] + terms[1])
