"""Stratified ray sampling with occupancy-grid empty-space skipping (Instant-NGP)."""

from __future__ import annotations

from collections.abc import Callable

import torch

from seafuse_recon.cameras import RayBundle


def stratified_samples(rays: RayBundle, num: int, *, jitter: bool) -> torch.Tensor:
    """Sample distances [R x num] between near and far (sorted), jittered inside each bin."""
    u = torch.linspace(0.0, 1.0, num, device=rays.origins.device)[None].expand(len(rays), num)
    if jitter:
        u = u + (torch.rand_like(u) - 0.5) / num
        u = u.clamp(0.0, 1.0).sort(dim=-1).values
    return rays.near[:, None] + (rays.far - rays.near)[:, None] * u


def dilate_one_cell(mask: torch.Tensor) -> torch.Tensor:
    """bool [X x Y x Z] -> the mask dilated by its 3 x 3 x 3 neighbourhood, one axis at a time (boolean ORs of
    shifted slices: far cheaper than a 3-D max pool in float)."""
    for axis in range(mask.dim()):
        out, n = mask.clone(), mask.shape[axis]
        out.narrow(axis, 1, n - 1).logical_or_(mask.narrow(axis, 0, n - 1))
        out.narrow(axis, 0, n - 1).logical_or_(mask.narrow(axis, 1, n - 1))
        mask = out
    return mask


class OccupancyGrid:
    """A coarse grid over the box marking cells that may hold geometry (bool [res^3])."""

    def __init__(self, aabb: torch.Tensor, *, resolution: int, threshold: float) -> None:
        self.aabb = aabb
        self.resolution = resolution
        self.threshold = threshold
        self.values = torch.zeros((resolution,) * 3)
        self.mask = torch.ones((resolution,) * 3, dtype=torch.bool)
        self.active = False
        self.updates = 0

    def cell_index(self, x: torch.Tensor) -> torch.Tensor:
        """World points [N x 3] -> integer cells [N x 3] (clamped)."""
        low, high = self.aabb
        return ((x - low) * (self.resolution / (high - low))).long().clamp_(0, self.resolution - 1)

    def occupied(self, x: torch.Tensor) -> torch.Tensor:
        """World points [N x 3] -> bool [N]; everything is occupied before the first update."""
        if not self.active:
            return torch.ones(x.shape[0], dtype=torch.bool, device=x.device)
        c, r = self.cell_index(x), self.resolution
        return self.mask.reshape(-1)[(c[:, 0] * r + c[:, 1]) * r + c[:, 2]]  # one flat gather, not three indices

    @torch.no_grad()
    def update(
        self,
        opacity_fn: Callable[[torch.Tensor, float], torch.Tensor],
        *,
        decay: float = 0.9,
        max_cells: int = 65536,
        generator: torch.Generator | None = None,
    ) -> None:
        """Re-evaluate cells: opacity_fn(points [N x 3], cell size m) -> opacity [N] in [0, 1].

        The first update visits every cell; later ones a random subset of `max_cells` (as
        Instant-NGP does), which keeps the cost of an update bounded on large grids.
        """
        r = self.resolution
        total = r**3
        cells = (
            torch.arange(total)
            if self.updates == 0 or total <= max_cells
            else torch.randint(total, (max_cells,), generator=generator)
        )
        idx = torch.stack([cells // (r * r), cells // r % r, cells % r], dim=-1)
        size = (self.aabb[1] - self.aabb[0]) / r
        x = self.aabb[0] + (idx + torch.rand(idx.shape, generator=generator)) * size
        values = torch.cat([opacity_fn(chunk, float(size.max())) for chunk in x.split(65536)])
        self.updates += 1
        flat = self.values.reshape(-1)
        flat[cells] = torch.maximum(flat[cells] * decay, values)
        # Dilate by one cell so that surfaces between two cell samples are not lost.
        mask = dilate_one_cell(self.values > self.threshold)
        # An (almost) empty grid means the field has not found the scene yet: keep sampling everywhere.
        if float(mask.float().mean()) < 0.002:
            self.active = False
            return
        self.mask = mask
        self.active = True


def expand_mask_along_ray(mask: torch.Tensor) -> torch.Tensor:
    """Samples [R x S] bool -> also mark each kept sample's neighbours on the ray, so that every
    interval touching occupied space has both end points evaluated."""
    out = mask.clone()
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out
