"""Descriptor maps of image 1 turned by every angle of the dense search (dense_search.py), with the cells
that carry content.

Why a class: the cell masks depend on the canvas geometry only, so it keeps them for the last image size
(~10 ms per 512 px pair).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812

from .canvas import rotated_canvases, same_canvas_back
from .dense_search import DenseSearchConfig, valid_cells
from .model import LocalFeatureNet
from .precision import element_size

DENSE_BATCH_BYTES = 6 * 256 * 256 * 4
"""Input bytes of the turned canvases per backbone call: 6 float32 canvases of 256 x 256 px, 12 in bfloat16 (a
cache-size choice, not a result knob: `dense_batch`)."""


def dense_batch(canvas_shape: tuple[int, int], bytes_per_value: int) -> int:
    """Turned canvases of canvas_shape (h, w) per backbone call at `DENSE_BATCH_BYTES`, at least 1. Why bytes: in
    float32 one call of all 24 canvases spilled the caches of a 2-core box (116 ms for 24 x 256 px at once vs 68
    in batches of 6, AMD EPYC, 2 threads); bfloat16 activations take half the bytes, and 12 bfloat16 canvases a
    call took 0.8x the time of 6 (36 x 256 px)."""
    return max(1, DENSE_BATCH_BYTES // (canvas_shape[0] * canvas_shape[1] * bytes_per_value))


class CanvasMaps:
    """`maps(g1, angles)` -> ((deg, canvas px -> resized image-1 px) per angle, unit descriptor maps
    [A x D x h x w], valid cells [A x h x w]), every canvas the size of g1."""

    def __init__(self, local: LocalFeatureNet, config: DenseSearchConfig) -> None:
        self.local = local
        self.config = config
        self._valid_cells: dict[tuple, torch.Tensor] = {}  # (shape, angles) -> masks, one image shape

    @torch.inference_mode()
    def maps(self, g1: np.ndarray, angles: list[float]) -> tuple[list, torch.Tensor, torch.Tensor]:
        """Image 1 [h x w] turned by each angle (deg) on its own h x w canvas, described in batches."""
        canvases = rotated_canvases(g1, angles, "same")  # one size: a single batched pass
        backs = [same_canvas_back(g1.shape, deg) for deg in angles]
        images = torch.from_numpy(np.stack([image for _, image, _ in canvases]))[:, None]
        batch = dense_batch(tuple(images.shape[2:]), element_size(self.local))
        maps = torch.cat([self.local.describe(chunk) for chunk in images.split(batch)])
        valid = self._cells(g1.shape, angles, backs, tuple(images.shape[2:]))
        return list(zip(angles, backs, strict=True)), F.normalize(maps, dim=1), valid

    def _cells(self, shape, angles, backs, canvas_shape) -> torch.Tensor:
        """`valid_cells` of the canvases, kept while the image size stays."""
        key = (shape, tuple(angles))
        if key not in self._valid_cells:
            if any(held[0] != shape for held in self._valid_cells):
                self._valid_cells.clear()  # another image size: the old masks are not needed again
            self._valid_cells[key] = valid_cells(backs, canvas_shape, LocalFeatureNet.stride, image_shape=shape)
        return self._valid_cells[key]
