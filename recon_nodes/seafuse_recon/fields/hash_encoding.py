"""Multiresolution hash encoding (Instant-NGP, paper 001) in pure PyTorch.

Each level l has a grid of resolution N_l = floor(N_min * b^l); the 8 vertices of the cell holding
a point are looked up in a per-level table (direct indexing while the grid fits, spatial hash
otherwise) and trilinearly interpolated.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from seafuse_recon.fields import hash_native

# Instant-NGP's hash primes (the first is 1 so that x varies fastest in memory).
_PRIMES = (1, 2654435761, 805459861)


class HashEncoding(nn.Module):
    """Encode points of the unit cube [N x 3] into [N x L*F] features."""

    def __init__(
        self,
        *,
        num_levels: int = 12,
        features_per_level: int = 2,
        log2_hashmap_size: int = 15,
        base_resolution: int = 16,
        max_resolution: int = 512,
        init_scale: float = 1e-4,
    ) -> None:
        super().__init__()
        self.num_levels = num_levels
        self.features_per_level = features_per_level
        self.table_size = 2**log2_hashmap_size
        growth = math.exp((math.log(max_resolution) - math.log(base_resolution)) / max(num_levels - 1, 1))
        res = torch.tensor([math.floor(base_resolution * growth**level) for level in range(num_levels)])
        self.register_buffer("resolutions", res.to(torch.float32), persistent=False)
        # A level whose (res + 1)^3 vertices fit in the table is indexed densely: no collisions.
        dense = (res + 1) ** 3 <= self.table_size
        # Resolutions grow with the level, so the dense levels are a prefix.
        self.num_dense = int(dense.sum())
        self.register_buffer("offsets", torch.arange(num_levels) * self.table_size, persistent=False)
        self.table = nn.Parameter(torch.empty(num_levels * self.table_size, features_per_level).uniform_(-1, 1))
        with torch.no_grad():
            self.table.mul_(init_scale)
        # Coarse-to-fine weights per level (BARF-style), set by the trainer; 1 = enabled.
        self.register_buffer("level_weights", torch.ones(num_levels), persistent=False)
        # The fused CPU kernel where it applies (hash_native.applies); False = always this module's PyTorch code.
        self.use_fused = True

    @property
    def output_dim(self) -> int:
        return self.num_levels * self.features_per_level

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Points [N x 3] in [0, 1]^3 -> features [N x L*F]; points outside are clamped.

        Per-axis hash terms and weights are computed for the two neighbours on each axis and
        combined by broadcasting ([N x L x 2 x 2 x 2]), which is much cheaper than expanding the
        8 corners first. On the CPU, for points that need no gradient, the fused kernel computes the
        same sums in one pass (hash_kernel.cpp).
        """
        if self.use_fused and hash_native.applies(x, self.table):
            return hash_native.FusedHashEncoding.apply(
                x.contiguous(), self.table, self.resolutions, self.level_weights, self.num_dense, self.table_size
            )
        n = x.shape[0]
        res = self.resolutions[None, :, None]
        scaled = x.clamp(0.0, 1.0)[:, None, :] * res  # [N x L x 3]
        base = torch.minimum(torch.floor(scaled), res - 1)
        frac = scaled - base
        b = base.to(torch.int64)
        nb = torch.stack([b, b + 1], dim=-1)  # [N x L x 3 x 2]
        # Coarse levels come first and are indexed densely; only the fine ones need the hash.
        nd = self.num_dense
        res1 = (self.resolutions[:nd] + 1).to(torch.int64)[None, :, None]
        dn = nb[:, :nd]
        dx, dy, dz = dn[:, :, 0], dn[:, :, 1] * res1, dn[:, :, 2] * res1 * res1
        dense = dx[..., :, None, None] + dy[..., None, :, None] + dz[..., None, None, :]
        hn = nb[:, nd:]
        hx, hy, hz = hn[:, :, 0] * _PRIMES[0], hn[:, :, 1] * _PRIMES[1], hn[:, :, 2] * _PRIMES[2]
        hashed = (hx[..., :, None, None] ^ hy[..., None, :, None] ^ hz[..., None, None, :]) & (self.table_size - 1)
        idx = torch.cat([dense, hashed], dim=1)
        idx = idx.reshape(n, self.num_levels, 8) + self.offsets[None, :, None]
        wt = torch.stack([1 - frac, frac], dim=-1)  # [N x L x 3 x 2]
        w = wt[:, :, 0, :, None, None] * wt[:, :, 1, None, :, None] * wt[:, :, 2, None, None, :]
        w = w.reshape(n, self.num_levels, 8) * self.level_weights.to(x.dtype)[None, :, None]
        feats = self.table[idx]  # [N x L x 8 x F]
        out = (w[..., None] * feats).sum(dim=2)
        return out.reshape(n, self.output_dim)

    def set_progress(self, progress: float) -> None:
        """Coarse-to-fine: enable levels gradually as progress goes 0 -> 1 (cosine ramp per level)."""
        alpha = float(min(max(progress, 0.0), 1.0)) * self.num_levels
        k = torch.arange(self.num_levels, dtype=torch.float32, device=self.level_weights.device)
        ramp = (1 - torch.cos(torch.clamp(alpha - k, 0.0, 1.0) * math.pi)) / 2
        ramp[0] = 1.0
        self.level_weights.copy_(ramp)
