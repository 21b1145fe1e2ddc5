"""Underwater image formation (paper 001): direct signal attenuated with range plus backscatter.

C = J * exp(-beta_D * z) + B_inf * (1 - exp(-beta_B * z)) per colour channel, with z the ray
termination distance; rays that leave the scene (accumulation < 1) see pure backscatter B_inf.
"""

from __future__ import annotations

import torch
from torch import nn


class WaterMedium(nn.Module):
    """Learnable per-channel attenuation beta_D, backscatter beta_B and veiling light B_inf."""

    def __init__(self) -> None:
        super().__init__()
        self.log_beta_d = nn.Parameter(torch.full((3,), -2.0))
        self.log_beta_b = nn.Parameter(torch.full((3,), -2.0))
        self.b_inf_logit = nn.Parameter(torch.zeros(3))

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor, acc: torch.Tensor) -> torch.Tensor:
        """Object radiance [R x 3], depth [R] (m), accumulation [R] -> observed colour [R x 3]."""
        z = depth[:, None].clamp(min=0.0)
        b_inf = torch.sigmoid(self.b_inf_logit)[None]
        direct = rgb * torch.exp(-self.log_beta_d.exp()[None] * z)
        back = b_inf * (1 - torch.exp(-self.log_beta_b.exp()[None] * z))
        return (direct + back) * acc[:, None] + b_inf * (1 - acc[:, None])
