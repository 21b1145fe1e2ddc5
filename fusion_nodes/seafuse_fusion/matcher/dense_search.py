"""Dense descriptor correlation search: rotation x scale x shift hypotheses without keypoint matching.

Why: the rotation search of the attention matcher (pipeline.py) costs one matcher call per rotation,
canvas and network (20 s per 512 px pair for the paper000 profile); descriptor mutual nearest neighbours
per rotation are cheap but find a right fit on only about half of the real validation pairs. Here the
dense local-descriptor map of image 0 is cross-correlated with the map of every turned and rescaled
image 1 over all shifts at once (FFT): the score of a shift is the mean descriptor similarity of all
overlapping cells, an aggregate over the whole image instead of a few hundred argmax decisions. The
best peaks become similarity hypotheses, ranked by the dense CFOG verifier and refined by the
attention matcher on aligned canvases (pipeline.py), which recovers the precision the stride-8 cell
grid and the rotation grid leave out.

Cost on 2 cores for a 256 px processed pair: one batched backbone pass over the turned canvases
(local descriptors only) and one batched FFT per scale on the descriptors projected onto their
`components` principal axes (the correlation sums over channels, so this keeps it almost exact).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812

from seafuse_common.config import require

from .precision import PRECISIONS
from .shift_geometry import (
    ShiftGeometries,
    resampled,
)
from .weights import SEARCH_CHECKPOINT


@dataclass
class DenseSearchConfig:
    """Dense correlation search (`matching.search: dense` or `both`)."""

    scales: tuple[float, ...] = (0.8, 0.9, 1.0, 1.12, 1.25)
    """Scale factors of image 1's descriptor map searched, each in [0.25, 4]."""
    components: int = 12
    """Principal axes of image 0's descriptors correlated, 0 = all channels, >= 0."""
    hypotheses: int = 10
    """Best (rotation, scale, shift) peaks scored by the verifier, >= 1."""
    min_overlap: float = 0.5
    """Least fraction of image 0's cells overlapping image 1 at a searched shift, (0, 1]."""
    network: str = SEARCH_CHECKPOINT
    """Local head that describes both images for the search (a file in the checkpoints folder); empty = the primary network's."""
    precision: Literal["auto", "float32", "bfloat16"] = "auto"
    """Arithmetic of the dense match's local-head passes: auto (bfloat16 where the CPU has it in hardware), float32, bfloat16."""

    def validate(self) -> None:
        require(len(self.scales) >= 1 and all(0.25 <= s <= 4 for s in self.scales), "dense.scales in [0.25, 4]")
        require(self.components >= 0, "dense.components must be >= 0")
        require(self.hypotheses >= 1, "dense.hypotheses must be >= 1")
        require(0 < self.min_overlap <= 1, "dense.min_overlap must be in (0, 1]")
        require(self.precision in PRECISIONS, f"dense.precision must be one of {', '.join(PRECISIONS)}")


@dataclass
class ShiftPeak:
    """The best shift of one (canvas, scale): image-0 cell (i, j) lies on cell (i + dy, j + dx) of the
    rescaled canvas map."""

    score: float
    """Mean (centred) descriptor similarity over the overlapping cells."""
    canvas: int
    """Index into the canvases given to `correlation_peaks`."""
    scale: float
    shift_cells: tuple[int, int]
    """(dx, dy) in cells of the rescaled canvas map."""


def valid_cells(
    backs: list[np.ndarray], shape: tuple[int, int], stride: int, *, image_shape: tuple[int, int] | None = None
) -> torch.Tensor:
    """[B x h/stride x w/stride] 1 where a cell lies wholly inside the turned image (corners cut by the
    turn carry no content). backs: [3 x 3] canvas px -> image px per canvas; shape: canvas (h, w);
    image_shape: the image's (h, w) when it is not the canvas's."""
    h, w = shape
    ones = np.ones(image_shape or shape, np.float32)
    masks = [cv2.warpPerspective(ones, np.linalg.inv(back), (w, h), flags=cv2.INTER_NEAREST) for back in backs]
    pooled = F.avg_pool2d(torch.from_numpy(np.stack(masks))[:, None], stride)[:, 0]
    return (pooled > 0.99).float()


def _project(desc0: torch.Tensor, desc1: torch.Tensor, components: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Centre image 0's map and project both maps onto its first `components` principal axes."""
    d = desc0.shape[0]
    desc0 = desc0 - desc0.mean((1, 2), keepdim=True)
    if components <= 0 or components >= d:
        return desc0, desc1
    flat0 = desc0.reshape(d, -1)
    # The axes from the [D x D] Gram matrix: the SVD of the [D x h*w] map took 6 ms of a 512 px pair, this
    # 0.5 ms (the same subspace within 1e-6; eigh sorts ascending). Products, not einsum: einsum's
    # output strides slowed every step after it (rescale, FFT) and it took 3 ms instead of 1.
    basis = torch.linalg.eigh(flat0 @ flat0.T).eigenvectors[:, -components:].flip(1).T.contiguous()  # [k x D]
    b, _, h1, w1 = desc1.shape
    return (basis @ flat0).view(components, *desc0.shape[1:]), (basis @ desc1.reshape(b, d, -1)).view(b, -1, h1, w1)


def _centred(maps: torch.Tensor, valid: torch.Tensor, counts: torch.Tensor) -> torch.Tensor:
    """Maps [B x C x h x w] minus their mean over the valid cells [B x h x w], zero outside them."""
    mean = (maps * valid[:, None]).sum((2, 3), keepdim=True) / counts
    return (maps - mean) * valid[:, None]


@torch.inference_mode()
def correlation_peaks(
    desc0: torch.Tensor,
    desc1: torch.Tensor,
    valid1: torch.Tensor,
    config: DenseSearchConfig,
    *,
    geometries: ShiftGeometries | None = None,
) -> list[ShiftPeak]:
    """Best shift per (canvas, scale), best first.

    desc0 [D x h0 x w0] (image 0's unit-norm descriptor map), desc1 [B x D x h1 x w1] (one map per
    canvas of image 1), valid1 [B x h1 x w1] (cells with content). Linear (zero-padded) correlation, so
    no shift wraps around; the score is normalised by the overlapping cell count. geometries: where the
    geometry-only terms are kept between calls (the same peaks either way).
    """
    a, b = _project(desc0, desc1, config.components)
    shape0 = tuple(a.shape[1:])
    geometries = geometries if geometries is not None else ShiftGeometries()  # none kept: this call's own
    found = geometries.get(valid1, shape0, config.scales, config.min_overlap)
    peaks, spectra0 = [], {}
    for scale, geometry in zip(config.scales, found, strict=True):
        m = _centred(resampled(b, geometry.valid.shape[1:]), geometry.valid, geometry.cells)
        if geometry.size not in spectra0:  # image 0's spectrum, shared by the scales of one FFT size
            spectra0[geometry.size] = torch.fft.rfft2(a, s=geometry.size).conj()
        num = _correlation(torch.fft.rfft2(m, s=geometry.size), spectra0[geometry.size], geometry.size)
        peaks += _peaks_of(num / geometry.count, geometry.skipped, geometry.size, shape0, scale)
    peaks.sort(key=lambda p: -p.score)
    return peaks[: config.hypotheses]


def _correlation(spectrum1: torch.Tensor, spectrum0_conj: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """[B x H x W] channel-summed circular correlation at `size`: spectrum1 [B x k x F] of the canvas maps,
    spectrum0_conj [k x F] the conjugate spectrum of image 0's map."""
    return torch.fft.irfft2((spectrum1 * spectrum0_conj[None]).sum(1), s=size)


def _peaks_of(score: torch.Tensor, skipped: torch.Tensor, size, shape0, scale: float) -> list[ShiftPeak]:
    """The best shift of each canvas from its scores [B x H x W] at the FFT indices (skipped ones excluded)."""
    h0, w0 = shape0
    best = score.masked_fill(skipped, -1.0).flatten(1).max(1)
    peaks = []
    for canvas, (value, index) in enumerate(zip(best.values.tolist(), best.indices.tolist())):
        dy, dx = divmod(index, size[1])
        dy, dx = dy - size[0] if dy > size[0] - h0 else dy, dx - size[1] if dx > size[1] - w0 else dx
        peaks.append(ShiftPeak(value, canvas, float(scale), (dx, dy)))
    return peaks


def peak_to_canvas(peak: ShiftPeak, stride: int) -> np.ndarray:
    """[3 x 3] resized image-0 px -> canvas px of a peak (cell centres at stride * c + (stride - 1) / 2;
    the rescaled map's cell u is cell (u + 0.5) / scale - 0.5 of the canvas map, so a shift cell is
    stride / scale canvas px)."""
    s, (dx, dy) = peak.scale, peak.shift_cells
    step = stride / s
    return np.array([[1 / s, 0.0, 0.5 / s - 0.5 + step * dx], [0.0, 1 / s, 0.5 / s - 0.5 + step * dy],
                     [0.0, 0.0, 1.0]])  # fmt: skip
