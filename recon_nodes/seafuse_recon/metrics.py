"""Image and geometry metrics: PSNR, SSIM (Gaussian window, as in the papers), Chamfer-L1."""

from __future__ import annotations

import numpy as np
import torch
from torch.nn.functional import conv2d


def psnr(pred: torch.Tensor, gt: torch.Tensor) -> float:
    """Images in [0, 1] (any shape) -> PSNR in dB."""
    mse = torch.mean((pred.float() - gt.float()) ** 2).clamp(min=1e-10)
    return float(-10.0 * torch.log10(mse))


def ssim(pred: torch.Tensor, gt: torch.Tensor, *, window: int = 11, sigma: float = 1.5) -> float:
    """SSIM of two images [H x W x C] in [0, 1] (Wang et al. 2004, Gaussian 11 x 11, sigma 1.5)."""
    x = pred.float().permute(2, 0, 1)[None]
    y = gt.float().permute(2, 0, 1)[None]
    c = x.shape[1]
    # Small previews: shrink the window to fit (odd size).
    window = min(window, (min(x.shape[2], x.shape[3]) - 1) // 2 * 2 + 1)
    g = torch.exp(-((torch.arange(window) - window // 2) ** 2) / (2 * sigma**2))
    g = g / g.sum()
    kernel = (g[:, None] * g[None, :]).expand(c, 1, window, window).contiguous()

    def blur(z: torch.Tensor) -> torch.Tensor:
        return conv2d(z, kernel, groups=c)

    mu_x, mu_y = blur(x), blur(y)
    sxx = blur(x * x) - mu_x**2
    syy = blur(y * y) - mu_y**2
    sxy = blur(x * y) - mu_x * mu_y
    c1, c2 = 0.01**2, 0.03**2
    num = (2 * mu_x * mu_y + c1) * (2 * sxy + c2)
    den = (mu_x**2 + mu_y**2 + c1) * (sxx + syy + c2)
    return float((num / den).mean())


def chamfer_l1(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Chamfer-L1: mean nearest-neighbour distance a->b and b->a, averaged, metres."""
    from scipy.spatial import cKDTree

    if len(a) == 0 or len(b) == 0:
        return float("inf")
    d_ab, _ = cKDTree(b).query(a)
    d_ba, _ = cKDTree(a).query(b)
    return float(0.5 * (d_ab.mean() + d_ba.mean()))


def sample_mesh(vertices: np.ndarray, faces: np.ndarray, num: int, *, seed: int = 0) -> np.ndarray:
    """Area-weighted uniform samples [num x 3] on a triangle mesh."""
    rng = np.random.default_rng(seed)
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if len(faces) == 0 or area.sum() <= 0:
        return np.zeros((0, 3))
    pick = rng.choice(len(faces), size=num, p=area / area.sum())
    r1, r2 = np.sqrt(rng.random(num)), rng.random(num)
    t = tri[pick]
    return (1 - r1)[:, None] * t[:, 0] + (r1 * (1 - r2))[:, None] * t[:, 1] + (r1 * r2)[:, None] * t[:, 2]
