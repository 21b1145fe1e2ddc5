"""Volume rendering (paper 000 eqs. 1-4) with density or NeuS SDF alphas (eq. 7)."""

from __future__ import annotations

import torch


def density_alpha(sigma: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Densities [R x S] at distances [R x S] -> interval alphas [R x S-1] = 1 - exp(-sigma delta)."""
    delta = t[:, 1:] - t[:, :-1]
    return 1.0 - torch.exp(-sigma[:, :-1] * delta)


def sdf_alpha(sdf: torch.Tensor, s: torch.Tensor | float) -> torch.Tensor:
    """SDF [R x S] at sorted samples -> interval alphas [R x S-1] of paper 000 eq. 7:
    alpha_i = max((Phi_s(phi(t_i)) - Phi_s(phi(t_i+1))) / Phi_s(phi(t_i)), 0), Phi_s = sigmoid(s z)."""
    phi = torch.sigmoid(sdf * s)
    alpha = (phi[:, :-1] - phi[:, 1:]) / (phi[:, :-1] + 1e-6)
    return alpha.clamp(0.0, 1.0)


def render_weights(alpha: torch.Tensor) -> torch.Tensor:
    """Alphas [R x S] -> weights w_i = T_i alpha_i with T_i = prod_{j<i} (1 - alpha_j)."""
    trans = torch.cumprod(torch.cat([torch.ones_like(alpha[:, :1]), 1.0 - alpha + 1e-10], dim=-1), dim=-1)
    return alpha * trans[:, :-1]


def composite(weights: torch.Tensor, values: torch.Tensor, background: torch.Tensor | None = None) -> torch.Tensor:
    """Weights [R x S], values [R x S x C] -> [R x C] (+ (1 - acc) * background [C])."""
    out = (weights[..., None] * values).sum(dim=1)
    if background is not None:
        out = out + (1.0 - weights.sum(dim=1, keepdim=True)) * background
    return out


def expected_depth(weights: torch.Tensor, t: torch.Tensor, far: torch.Tensor) -> torch.Tensor:
    """Depth [R]: sum w_i t_mid_i + (1 - acc) far (missing opacity counts as 'far')."""
    mid = 0.5 * (t[:, 1:] + t[:, :-1])
    acc = weights.sum(dim=1)
    return (weights * mid).sum(dim=1) + (1.0 - acc).clamp(min=0.0) * far


def sample_pdf(bins: torch.Tensor, weights: torch.Tensor, num: int, *, jitter: bool) -> torch.Tensor:
    """Inverse-transform sampling of `num` distances [R x num] from bin edges [R x B+1] and weights [R x B]."""
    w = weights + 1e-5
    pdf = w / w.sum(dim=-1, keepdim=True)
    cdf = torch.cat([torch.zeros_like(pdf[:, :1]), torch.cumsum(pdf, dim=-1)], dim=-1)
    u = torch.rand(cdf.shape[0], num) if jitter else torch.linspace(0, 1, num).expand(cdf.shape[0], num)
    u = u.contiguous().to(cdf)
    idx = torch.searchsorted(cdf, u, right=True).clamp(1, cdf.shape[1] - 1)
    c0, c1 = cdf.gather(1, idx - 1), cdf.gather(1, idx)
    b0, b1 = bins.gather(1, idx - 1), bins.gather(1, idx)
    frac = (u - c0) / torch.where(c1 - c0 < 1e-5, torch.ones_like(c0), c1 - c0)
    return b0 + frac * (b1 - b0)
