"""Descriptor maps of image 1 turned by every angle of the dense search (dense_search.py), with the cells
that carry content.

Why a class: the cell masks depend on the canvas geometry only, so it keeps them for the last image size
(~10 ms per 512 px pair), and the three ways to get the maps (every canvas described, `dense.steer`,
`dense.quarter_turns`) share the one backbone call and its batching.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812

from .canvas import rot90_matrix, rotated_canvases, same_canvas_back, transposed_canvas
from .dense_search import DenseSearchConfig, turned_maps, valid_cells
from .model import LocalFeatureNet, turn_descriptor_map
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

    def __init__(self, local: LocalFeatureNet, config: DenseSearchConfig, *, turn_groups: int = 1) -> None:
        self.local = local
        self.config = config
        self.turn_groups = turn_groups  # how a quarter turn acts on the descriptors (ModelConfig.turn_groups)
        self._valid_cells: dict[tuple, torch.Tensor] = {}  # (shape, angles, transposed) -> masks, one shape

    @torch.inference_mode()
    def maps(self, g1: np.ndarray, angles: list[float]) -> tuple[list, torch.Tensor, torch.Tensor]:
        """Image 1 [h x w] turned by each angle (deg) on its own h x w canvas, described."""
        if self.config.quarter_turns:
            return self._quarter_turned(g1, angles)
        return self._described(g1, angles)

    def _described(self, g1: np.ndarray, angles: list[float], *, transposed: bool = False):
        """The backbone on every turned canvas (with `steer` > 1 only on the middle angle of each run, whose map
        is then turned to the others); transposed: on the w x h canvases of `transposed_canvas` instead."""
        stride, steer = LocalFeatureNet.stride, self.config.steer
        runs = [angles[i : i + steer] for i in range(0, len(angles), steer)]
        described = [run[len(run) // 2] for run in runs]
        if transposed:
            canvases = [(deg, *transposed_canvas(g1, deg)) for deg in described]
            backs = [back for _, _, back in canvases]
        else:
            canvases = rotated_canvases(g1, described, "same")  # one size: a single batched pass
            backs = [same_canvas_back(g1.shape, deg) for deg in angles]
        images = torch.from_numpy(np.stack([image for _, image, _ in canvases]))[:, None]
        batch = dense_batch(tuple(images.shape[2:]), element_size(self.local))
        maps = torch.cat([self.local.describe(chunk) for chunk in images.split(batch)])
        valid = self._cells(g1.shape, angles, backs, tuple(images.shape[2:]), transposed=transposed)
        if steer > 1:
            source = [index for index, run in enumerate(runs) for _ in run]
            to_source = [np.linalg.inv(canvases[j][2]) @ back for j, back in zip(source, backs, strict=True)]
            maps, kept = turned_maps(
                maps[source], valid[[angles.index(d) for d in described]][source], to_source, stride
            )
            valid = valid * kept
        return list(zip(angles, backs, strict=True)), F.normalize(maps, dim=1), valid

    def _cells(self, shape, angles, backs, canvas_shape, *, transposed: bool) -> torch.Tensor:
        """`valid_cells` of the canvases, kept while the image size stays."""
        key = (shape, tuple(angles), transposed)
        if key not in self._valid_cells:
            if any(held[0] != shape for held in self._valid_cells):
                self._valid_cells.clear()  # another image size: the old masks are not needed again
            self._valid_cells[key] = valid_cells(backs, canvas_shape, LocalFeatureNet.stride, image_shape=shape)
        return self._valid_cells[key]

    def _quarter_turned(self, g1: np.ndarray, angles: list[float]):
        """The backbone on the canvases of the angles modulo 90 deg only: the map of b + 90 k is the map of b
        turned by k quarter turns (exact on the cell grid; the descriptors must then be equivariant to quarter
        turns, `train.quarter_turn_loss`). For odd k on a non-square image it is the map of b on the w x h
        canvas (`transposed_canvas`), so every angle keeps its own canvas: 9 passes on the 10 deg grid (18 for
        a non-square image) instead of 36."""
        bases = sorted({deg % 90.0 for deg in angles})
        turns = {deg: round((deg - deg % 90.0) / 90.0) % 4 for deg in angles}
        even = self._described(g1, bases)
        odd_needed = g1.shape[0] != g1.shape[1] and any(k % 2 for k in turns.values())
        odd = self._described(g1, bases, transposed=True) if odd_needed else even
        entries, turned, cells = [], [], []
        for deg in angles:
            k = turns[deg]
            canvases, maps, valid = odd if k % 2 else even
            index = bases.index(deg % 90.0)
            h, w = (side * LocalFeatureNet.stride for side in maps.shape[2:])  # the canvas of b
            entries.append((float(deg), canvases[index][1] @ rot90_matrix(k, w, h)))  # turned -> b's canvas -> image
            turned.append(turn_descriptor_map(maps[index : index + 1], k, self.turn_groups)[0])
            cells.append(torch.rot90(valid[index], k, dims=(0, 1)))
        return entries, torch.stack(turned), torch.stack(cells)
