"""BEV-Point radar encoder, rasterisation part (paper 003 Sec. 3.2).

Points (x, y, z, v) are projected onto an S x S grid over [-R, R]^2 (forward up, left on the
left: row = S/2 - x/r, col = S/2 - y/r with r = 2R/S), each point diffuses its density (1),
height (z) and value (|doppler|, rcs, or both as two channels) into a 5 x 5 neighbourhood with weights
w = exp(-(du^2 + dv^2) / (2 sigma^2)) (sigma = 1.5); with `mean_values` the height and value
channels are then divided by the density (weighted means instead of sums); every channel is normalised with
Clip((G - p2) / (p98 - p2), 0, 1). The CNN that follows lives in model.py (RadarBranch).
"""

from __future__ import annotations

import cv2
import numpy as np

from seafuse_fusion.detector.config import BevPointConfig


def gaussian_kernel(size: int, sigma: float) -> np.ndarray:
    """[size x size] unnormalised diffusion weights (1 at the centre)."""
    half = size // 2
    d = np.arange(-half, half + 1, dtype=np.float64)
    return np.exp(-(d[:, None] ** 2 + d[None, :] ** 2) / (2.0 * sigma**2))


def grid_indices(xy: np.ndarray, cfg: BevPointConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Map [N x 2] metric (x, y) to integer (row, col) cells; returns rows, cols, inside-mask."""
    r = 2.0 * cfg.range_m / cfg.size
    rows = np.floor(cfg.size / 2 - xy[:, 0] / r).astype(np.int64)
    cols = np.floor(cfg.size / 2 - xy[:, 1] / r).astype(np.int64)
    inside = (rows >= 0) & (rows < cfg.size) & (cols >= 0) & (cols < cfg.size)
    return rows, cols, inside


def value_columns(points: np.ndarray, cfg: BevPointConfig) -> list[np.ndarray]:
    """The per-point values diffused after height and density: [|doppler|], [rcs] or [|doppler|, rcs].

    points: [N x 5] (x, y, z, doppler, rcs); a cloud without an rcs column gives rcs 0.
    """
    rcs = points[:, 4] if points.shape[1] > 4 else np.zeros(len(points))
    return {"doppler": [np.abs(points[:, 3])], "rcs": [rcs], "both": [np.abs(points[:, 3]), rcs]}[cfg.value_channel]


def rasterize(points: np.ndarray, cfg: BevPointConfig) -> np.ndarray:
    """Diffused, unnormalised grids G = [height, density, value(s)] of shape [C x S x S] (float32),
    C = cfg.channels (3, or 4 for value_channel 'both').

    points: [N x >=4] (x, y, z, doppler[, rcs]); non-finite rows are ignored.
    """
    grids = np.zeros((cfg.channels, cfg.size, cfg.size), np.float32)
    if points.size == 0:
        return grids
    used = 4 if cfg.value_channel == "doppler" else 5  # the rcs column counts only when it is diffused
    pts = points[np.isfinite(points[:, :used]).all(axis=1)]
    rows, cols, inside = grid_indices(pts[:, :2], cfg)
    rows, cols = rows[inside], cols[inside]
    alphas = (pts[inside, 2], np.ones(len(rows)), *(v[inside] for v in value_columns(pts, cfg)))
    cells = rows * cfg.size + cols
    kernel = gaussian_kernel(cfg.kernel, cfg.sigma)[cfg.kernel // 2]  # its centre row: the 1-D factor
    for ch, alpha in enumerate(alphas):
        counts = np.bincount(cells, weights=alpha, minlength=cfg.size**2).reshape(cfg.size, cfg.size)
        # Separable symmetric kernel: correlation == convolution; cells outside the grid contribute nothing.
        grids[ch] = cv2.sepFilter2D(counts.astype(np.float32), -1, kernel, kernel, borderType=cv2.BORDER_CONSTANT)
    if cfg.mean_values:
        weight = np.where(grids[1] > 0, grids[1], 1.0)
        for ch in (0, *range(2, len(grids))):
            grids[ch] /= weight
    return grids


def normalize(grids: np.ndarray, cfg: BevPointConfig) -> np.ndarray:
    """Per-channel Clip((G - p_low) / (p_high - p_low), 0, 1) -> [C x S x S] float32.

    Percentiles are taken over the cells the diffusion reached (density > 0): with sparse radar
    most cells are empty and would collapse p2 and p98 to 0. Empty cells stay 0.
    """
    out = np.zeros_like(grids, dtype=np.float32)
    occupied = grids[1] > 0
    if not occupied.any():
        return out
    for ch in range(len(grids)):
        vals = grids[ch][occupied]
        lo, hi = np.percentile(vals, [cfg.clip_low_pct, cfg.clip_high_pct])
        span = hi - lo
        # Degenerate range (e.g. one point, constant value): occupied cells get 1.
        out[ch][occupied] = 1.0 if span <= 1e-9 else np.clip((vals - lo) / span, 0.0, 1.0)
    return out


def encode(points: np.ndarray, cfg: BevPointConfig) -> np.ndarray:
    """BEV-Point raster I_BEV = [F_z, F_c, F_v(, F_rcs)] in [0, 1], shape [C x S x S] float32."""
    pts = np.asarray(points, np.float64)
    if pts.ndim != 2:
        pts = pts.reshape(-1, 5) if pts.size else np.zeros((0, 5))
    return normalize(rasterize(pts, cfg), cfg)
