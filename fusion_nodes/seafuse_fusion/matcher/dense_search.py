"""Dense descriptor correlation search: rotation x scale x shift hypotheses without keypoint matching.

Why: the rotation search of the attention matcher (pipeline.py) costs one matcher call per rotation,
canvas and network (20 s per 512 px pair for the CLI default); descriptor mutual nearest neighbours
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

from seafuse_bags.config import require

from .precision import PRECISIONS
from .shift_geometry import (
    ShiftGeometries,
    cell_counts,
    fft_size,
    resampled,
    shift_geometry,
)

TURNS = {"quarter": 1, "half": 2, "none": 4}
"""Quarter turns per turn of image 0 (`DenseSearchConfig.turn_image0`); 4 = a full turn, none."""


@dataclass
class DenseSearchConfig:
    """Dense correlation search (`matching.search: dense` or `both`)."""

    scales: tuple[float, ...] = (0.8, 0.9, 1.0, 1.12, 1.25)
    """Scale factors applied to image 1's descriptor map (bilinear resampling; the descriptors are trained
    for 0.6-1.6x scale changes, so the map of a rescaled image is close to the rescaled map). Validation
    sim pairs (processed content scale 1.21): PCK@5 13.2 with (1.0,), 49.6 with (0.8, 1.0, 1.25). A finer
    grid ranks right peaks higher (docs/matcher.md, "Finer grid"): with 10 deg rotations and 6 hypotheses, 3 -> 5
    scales took PCK@5 (SRIF infrared / depth / sim) from 85.3 / 78.2 / 63.9 to 85.3 / 78.2 / 67.0 on
    validation and from 100.0 / 74.3 / 73.8 to 100.0 / 68.9 / 87.4 on the test split; 7 scales gave
    85.3 / 78.6 / 68.8 and 95.0 / 71.3 / 87.3."""
    components: int = 16
    """Principal axes of image 0's descriptors the correlation runs on (0 = all channels). 16 of 64
    gave the same validation PCK as 64 at a third of the FFT time; 8 lost 5 points on SRIF infrared."""
    hypotheses: int = 10
    """Best (rotation, scale, shift) peaks, one per turned canvas and scale, that are verified densely
    (docs/matcher.md, "Finer grid"). On the 10 deg x 5 grid, PCK@5 (SRIF infrared / depth / sim) for 6 ->
    8 -> 10 -> 16: validation 85.3 / 78.2 / 67.0 -> 85.2 / 78.9 / 68.4 -> 95.0 / 79.1 / 70.8 -> 100.0 /
    74.2 / 68.4, test split 100.0 / 68.9 / 87.4 -> 100.0 / 73.9 / 87.4 -> 100.0 / 73.9 / 93.7 -> 100.0 /
    69.2 / 93.7 (a right peak 10th by correlation has the best raw CFOG score of the 16 on sim pair 1)."""
    min_overlap: float = 0.25
    """Shifts where less than this fraction of image 0's cells overlaps image 1 are not considered (the node
    default and the budget profile: 0.5, `presets.DENSE_MIN_OVERLAP`; small-overlap shifts won wrong peaks)."""
    turn_image0: Literal["none", "half", "quarter"] = "none"
    """Which turns of each rotation image 0 takes instead of image 1 (exact pixel rotations, so one
    backbone pass per turn instead of one per rotation: image 1 turned by t + r deg against image 0 is
    image 0 turned by -t against image 1 turned by r). none (node default): image 1 takes every
    rotation (1 + 24 passes for the default rotations); half: 180 deg (2 + 12); quarter: 90 deg (4 + 6).
    Not the default because the descriptors of the turned image 0 rank the peaks differently: PCK@5 SRIF
    infrared / depth / sim, validation (1-20, seeds 200) none 80.9 / 71.9 / 65.0, half 85.2 / 74.4 /
    54.4, quarter 81.7 / 33.8 / 57.8; test split (41-60, seeds 100) none 100.0 / 66.5 / 78.9, half
    100.0 / 64.1 / 78.2, quarter 100.0 / 12.9 / 78.2 (quarter turns change the aspect ratio of the
    288 x 512 depth pairs' image 0)."""

    rescale: Literal["image1", "image0"] = "image1"
    """Which map each scale resamples: image1 = every canvas map of image 1 by the scale (one forward FFT of
    all canvas maps per scale), image0 = image 0's map by 1 / scale (the canvas maps' FFT computed once for
    all scales: the same geometry, the descriptors interpolated on the other side). image1 is the node
    default: image0 halves the search's time (~95 -> ~50 ms for 36 canvases x 5 scales, 2 cores) but gave
    PCK@5 (SRIF infrared / depth / sim) 90.0 / 78.7 / 71.8 against 95.0 / 79.1 / 70.8 on validation and
    100.0 / 74.2 / 93.8 against 100.0 / 73.9 / 93.7 on the test split."""

    steer: int = 1
    """Rotations served by each backbone pass: 1 = every rotation has its own turned canvas; n > 1 = the
    sorted rotations in runs of n, the middle one of each run turned and described, its descriptor map
    then turned (bilinear) to the run's other angles (the descriptors tolerate about +-10 deg of
    rotation; the map's layout is turned exactly). Needs `turn_image0: none`. 1 is the node default: the
    turned maps rank the peaks worse than maps of turned canvases. On the 10 deg grid, PCK@5 (SRIF infrared
    / depth / sim) with 3 (12 backbone passes instead of 36): validation 88.4 / 78.9 / 67.0 against 95.0 /
    79.1 / 70.8, test split 100.0 / 54.7 / 87.4 against 100.0 / 73.9 / 93.7; with 2: validation 90.2 /
    74.3 / 67.1."""

    quarter_turns: bool = False
    """Describe image 1 only on the canvases of the rotations modulo 90 deg and turn those descriptor maps by
    quarter turns for the other rotations (exact on the cell grid: 9 backbone passes instead of 36 on the
    10 deg grid). Needs a network whose descriptors are equivariant to quarter turns (`train.py
    --equivariance`, optionally `--turn-groups 4`), `turn_image0: none` and `steer: 1`. Off: the equivariant
    fine-tunes of the shipped network lost 10-20 validation PCK@5 points on SRIF (docs/matcher.md, "Faster
    FFT search, quarter turns tried"); the shipped network is not equivariant."""

    network: str = ""
    """Checkpoint of the local-descriptor network that describes both images for the search (`distill.py`:
    a narrower copy of the primary network's local head; a bare file name is looked up in the shipped
    checkpoints folder); empty = the primary network's own local head. The verifier, the polish and the
    guided matches keep the primary network either way."""

    precision: Literal["auto", "float32", "bfloat16"] = "auto"
    """Arithmetic of the local-head passes of a dense match (the turned canvases, image 0's maps, the guided
    matches' maps; precision.py): bfloat16 (a converted copy of the network), or float32. auto = bfloat16
    where the CPU has hardware bfloat16 (AVX512-BF16 / AMX), else float32. The backbone then takes ~0.75x its
    float32 time (AMD EPYC Zen 4, 2 threads) and the H of all 56 validation pairs were identical to float32; results
    differ between machines with and without it, never between two runs on one machine."""

    def validate(self) -> None:
        require(self.steer >= 1, "dense.steer must be >= 1")
        require(
            not self.quarter_turns or (self.steer == 1 and self.turn_image0 == "none"),
            "dense.quarter_turns needs dense.steer: 1 and dense.turn_image0: none",
        )
        require(self.steer == 1 or self.turn_image0 == "none", "dense.steer > 1 needs dense.turn_image0: none")
        require(self.rescale in ("image1", "image0"), "dense.rescale must be image1 or image0")
        require(len(self.scales) >= 1 and all(0.25 <= s <= 4 for s in self.scales), "dense.scales in [0.25, 4]")
        require(self.components >= 0, "dense.components must be >= 0")
        require(self.hypotheses >= 1, "dense.hypotheses must be >= 1")
        require(0 < self.min_overlap <= 1, "dense.min_overlap must be in (0, 1]")
        require(self.turn_image0 in TURNS, f"dense.turn_image0 must be one of {', '.join(TURNS)}")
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
    """(dx, dy) in cells of the rescaled map (rescaled = "image1") or of the canvas map ("image0": image 0's
    map rescaled by 1 / scale, its cell (i, j) on canvas cell (i + dy, j + dx))."""
    rescaled: str = "image1"
    """Which map the scale resampled (`DenseSearchConfig.rescale`)."""


def split_turns(rotations: tuple[float, ...], turn: str) -> dict[int, list[float]]:
    """Rotations (deg) -> {quarter turns q in 0..3: remainders r} with r + 90 q = rotation mod 360 and q a
    multiple of TURNS[turn] quarters (r in [0, 90) for quarter, [0, 180) for half, [0, 360) for none)."""
    if turn == "none":
        return {0: [float(deg) for deg in rotations]}  # as given (negative angles too)
    period = 90.0 * TURNS[turn]
    split: dict[int, list[float]] = {}
    for deg in rotations:
        turns, remainder = divmod(float(deg) % 360.0, period)
        split.setdefault(int(turns) * TURNS[turn], []).append(remainder)
    return split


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


def turned_maps(
    maps: torch.Tensor, valid: torch.Tensor, to_source: list[np.ndarray], stride: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Descriptor maps [B x D x h x w] and their valid cells [B x h x w] resampled (bilinear) through the
    pixel maps to_source [3 x 3] (target canvas px -> source canvas px, one per map): a cell is valid where
    all the source cells it interpolates are."""
    _, _, h, w = maps.shape
    rows, cols = np.mgrid[0:h, 0:w]
    centres = np.stack([stride * cols + (stride - 1) / 2, stride * rows + (stride - 1) / 2, np.ones_like(cols, float)])
    grids = []
    for M in to_source:
        src = np.tensordot(np.asarray(M, np.float64), centres, axes=1)
        cells = (src[:2] / src[2] - (stride - 1) / 2) / stride  # source cell coordinates (x, y)
        grids.append(np.stack([(cells[0] + 0.5) / w * 2 - 1, (cells[1] + 0.5) / h * 2 - 1], axis=-1))
    grid = torch.from_numpy(np.stack(grids).astype(np.float32))
    out = F.grid_sample(maps, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    kept = F.grid_sample(valid[:, None], grid, mode="bilinear", padding_mode="zeros", align_corners=False)[:, 0]
    return out, (kept > 0.99).float()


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
    if config.rescale == "image0":
        peaks = _peaks_rescaling_image0(a, b, valid1, config)
    else:
        shape0 = tuple(a.shape[1:])
        geometries = geometries if geometries is not None else ShiftGeometries()  # none kept: this call's own
        found = geometries.get(valid1, shape0, config.scales, config.min_overlap)
        peaks, spectra0 = [], {}
        for scale, geometry in zip(config.scales, found, strict=True):
            m = _centred(resampled(b, geometry.valid.shape[1:]), geometry.valid, geometry.cells)
            if geometry.size not in spectra0:  # image 0's spectrum, shared by the scales of one FFT size
                spectra0[geometry.size] = torch.fft.rfft2(a, s=geometry.size).conj()
            num = _correlation(torch.fft.rfft2(m, s=geometry.size), spectra0[geometry.size], geometry.size)
            peaks += _peaks_of(num / geometry.count, geometry.skipped, geometry.size, shape0, scale, "image1")
    peaks.sort(key=lambda p: -p.score)
    return peaks[: config.hypotheses]


def _correlation(spectrum1: torch.Tensor, spectrum0_conj: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """[B x H x W] channel-summed circular correlation at `size`: spectrum1 [B x k x F] of the canvas maps,
    spectrum0_conj [k x F] the conjugate spectrum of image 0's map."""
    return torch.fft.irfft2((spectrum1 * spectrum0_conj[None]).sum(1), s=size)


def _peaks_rescaling_image0(a: torch.Tensor, b: torch.Tensor, valid1: torch.Tensor, config) -> list[ShiftPeak]:
    """`correlation_peaks` with image 0's projected map a [k x h0 x w0] resampled by 1 / scale against the
    canvas maps b [B x k x h1 x w1] as they are: one FFT size (that of the largest image-0 map) for all."""
    _, h0, w0 = a.shape
    m = _centred(b, valid1, cell_counts(valid1))
    shapes = {scale: (max(1, round(h0 / scale)), max(1, round(w0 / scale))) for scale in config.scales}
    sizes = [fft_size(shape, m.shape[2:], config.min_overlap) for shape in shapes.values()]
    size = (max(h for h, _ in sizes), max(w for _, w in sizes))
    spectrum1 = torch.fft.rfft2(m, s=size)
    peaks = []
    for scale, shape in shapes.items():
        rescaled = (
            a if shape == (h0, w0) else F.interpolate(a[None], size=shape, mode="bilinear", align_corners=False)[0]
        )
        rescaled = rescaled - rescaled.mean((1, 2), keepdim=True)
        geometry = shift_geometry(valid1, shape, 1.0, config.min_overlap, size=size)
        num = _correlation(spectrum1, torch.fft.rfft2(rescaled, s=size).conj(), size)
        peaks += _peaks_of(num / geometry.count, geometry.skipped, size, shape, scale, "image0")
    return peaks


def _peaks_of(score: torch.Tensor, skipped: torch.Tensor, size, shape0, scale: float, rescaled: str) -> list[ShiftPeak]:
    """The best shift of each canvas from its scores [B x H x W] at the FFT indices (skipped ones excluded)."""
    h0, w0 = shape0
    best = score.masked_fill(skipped, -1.0).flatten(1).max(1)
    peaks = []
    for canvas, (value, index) in enumerate(zip(best.values.tolist(), best.indices.tolist())):
        dy, dx = divmod(index, size[1])
        dy, dx = dy - size[0] if dy > size[0] - h0 else dy, dx - size[1] if dx > size[1] - w0 else dx
        peaks.append(ShiftPeak(value, canvas, float(scale), (dx, dy), rescaled))
    return peaks


def peak_to_canvas(peak: ShiftPeak, stride: int) -> np.ndarray:
    """[3 x 3] resized image-0 px -> canvas px of a peak (cell centres at stride * c + (stride - 1) / 2;
    the rescaled map's cell u is cell (u + 0.5) / scale - 0.5 of the canvas map, or with image 0's map
    rescaled, image-0 cell c is cell (c + 0.5) / scale - 0.5 of its rescaled map). A shift cell is
    stride / scale canvas px when image 1's map was rescaled, stride px when image 0's was."""
    s, (dx, dy) = peak.scale, peak.shift_cells
    step = stride / s if peak.rescaled == "image1" else float(stride)
    return np.array([[1 / s, 0.0, 0.5 / s - 0.5 + step * dx], [0.0, 1 / s, 0.5 / s - 0.5 + step * dy],
                     [0.0, 0.0, 1.0]])  # fmt: skip
