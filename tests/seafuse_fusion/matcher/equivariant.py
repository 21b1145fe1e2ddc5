"""Inputs shared by the quarter-turn tests: descriptors exactly equivariant to quarter turns, smooth images."""

import cv2
import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812


def cell_statistics(images: torch.Tensor) -> torch.Tensor:
    """[B x 1 x H x W] -> [B x 8 x H/8 x W/8] statistics of each cell's pixels: exactly equivariant to quarter
    turns (a cell's pixel set turns with it), so turned maps are the maps of turned canvases."""
    cells = F.avg_pool2d(images, 8), F.max_pool2d(images, 8), -F.max_pool2d(-images, 8), F.avg_pool2d(images**2, 8)
    return torch.cat(cells + tuple(c * c for c in cells), 1)


def smooth_image(h: int, w: int, seed: int) -> np.ndarray:
    """[h x w] float32 noise of 8 px grain (cubic upsampling of an h/8 x w/8 grid)."""
    noise = np.random.default_rng(seed).random((h // 8, w // 8)).astype(np.float32)
    return cv2.resize(noise, (w, h), interpolation=cv2.INTER_CUBIC)
