"""Vanilla positional-encoding NeRF (8 x 256 MLP, coarse + fine), the benchmark baseline (paper 001)."""

from __future__ import annotations

import torch
from torch import nn


def positional_encoding(x: torch.Tensor, num_freqs: int, var: torch.Tensor | None = None) -> torch.Tensor:
    """[N x D] -> [N x D*(1+2F)]; with var [N x D] the integrated PE of mip-NeRF (paper 004 eq. 5):
    E[sin(2^l x)] = sin(2^l mu) exp(-4^l var / 2)."""
    freqs = 2.0 ** torch.arange(num_freqs, dtype=x.dtype, device=x.device)
    xb = x[:, None, :] * freqs[None, :, None]  # [N x F x D]
    damp = 1.0 if var is None else torch.exp(-0.5 * var[:, None, :] * freqs[None, :, None] ** 2)
    enc = torch.cat([torch.sin(xb) * damp, torch.cos(xb) * damp], dim=1).reshape(x.shape[0], -1)
    return torch.cat([x, enc], dim=-1)


class NeRFMLP(nn.Module):
    """The original NeRF MLP: 8 layers of 256 with a skip at layer 4, view-dependent colour."""

    def __init__(self, *, pos_freqs: int = 10, dir_freqs: int = 4, width: int = 256, depth: int = 8) -> None:
        super().__init__()
        self.pos_freqs, self.dir_freqs = pos_freqs, dir_freqs
        in_pos, in_dir = 3 * (1 + 2 * pos_freqs), 3 * (1 + 2 * dir_freqs)
        self.skip = depth // 2
        self.layers = nn.ModuleList(
            nn.Linear(in_pos if i == 0 else width + (in_pos if i == self.skip else 0), width) for i in range(depth)
        )
        self.sigma = nn.Linear(width, 1)
        self.feature = nn.Linear(width, width)
        self.rgb = nn.Sequential(nn.Linear(width + in_dir, width // 2), nn.ReLU(), nn.Linear(width // 2, 3))

    def forward(self, x: torch.Tensor, d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Normalised points [N x 3] in [-1, 1], unit directions [N x 3] -> (sigma [N], rgb [N x 3])."""
        px = positional_encoding(x, self.pos_freqs)
        h = px
        for i, layer in enumerate(self.layers):
            if i == self.skip:
                h = torch.cat([h, px], dim=-1)
            h = torch.relu(layer(h))
        sigma = torch.relu(self.sigma(h)[:, 0])
        rgb = torch.sigmoid(self.rgb(torch.cat([self.feature(h), positional_encoding(d, self.dir_freqs)], dim=-1)))
        return sigma, rgb


class VanillaNeRF(nn.Module):
    """Coarse and fine NeRF MLPs over an axis-aligned box."""

    def __init__(self, *, aabb: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("aabb", aabb.to(torch.float32).reshape(2, 3))
        self.coarse = NeRFMLP()
        self.fine = NeRFMLP()

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        """World points [N x 3] -> [-1, 1]^3 (times pi/2 would be NeRF's scaling; this is enough)."""
        return 2 * (x - self.aabb[0]) / (self.aabb[1] - self.aabb[0]) - 1
