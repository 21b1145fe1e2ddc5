"""The geometry of the dense search's FFT correlation (dense_search.py): the circular FFT size that is exact for
every admissible shift, the shifts it must skip, the bilinear resampling of the cell maps, and the overlap counts
of a set of turned canvases, which depend on the image sizes and the rotation grid only (`ShiftGeometries` keeps
them between calls)."""

from __future__ import annotations

import functools
import hashlib
import math
from dataclasses import dataclass

import torch


def resampled(maps: torch.Tensor, shape: tuple[int, int]) -> torch.Tensor:
    """Maps [... x h x w] resampled (bilinear, `resize_matrix`) to shape (h', w'); as they are at their own shape."""
    if tuple(maps.shape[-2:]) == tuple(shape):
        return maps
    return resize_matrix(maps.shape[-2], shape[0]) @ maps @ resize_matrix(maps.shape[-1], shape[1]).T


def rescaled_cells(valid1: torch.Tensor, scale: float) -> torch.Tensor:
    """Valid cells [B x h x w] resampled by scale: a cell is valid where all the cells it interpolates are."""
    if scale == 1.0:
        return valid1
    shape = (max(1, round(valid1.shape[1] * scale)), max(1, round(valid1.shape[2] * scale)))
    return (resampled(valid1, shape) > 0.99).float()


def cell_counts(valid: torch.Tensor) -> torch.Tensor:
    """[B x 1 x 1 x 1] valid cells per map (at least 1)."""
    return valid.sum((1, 2)).clamp(min=1)[:, None, None, None]


@functools.cache
def resize_matrix(size: int, new_size: int) -> torch.Tensor:
    """[new_size x size] bilinear resampling of one axis, the weights of `F.interpolate(mode="bilinear",
    align_corners=False)` (its result within a few float ulps). Why: the two products `rows @ map @ cols.T`
    resample the 576 small maps of a search (36 canvases x 16 components) 3-5x faster than interpolate."""
    ratio = torch.tensor(size / new_size, dtype=torch.float32)
    source = ((torch.arange(new_size, dtype=torch.float32) + 0.5) * ratio - 0.5).clamp(min=0)
    first = source.floor().long().clamp(max=size - 1)
    weight = source - first
    matrix = torch.zeros(new_size, size)
    index = torch.arange(new_size)
    matrix[index, first] += 1 - weight
    matrix[index, (first + 1).clamp(max=size - 1)] += weight
    return matrix


@dataclass
class ShiftGeometry:
    """What the FFT search of one scale needs of the canvas geometry alone (not of the descriptors)."""

    valid: torch.Tensor
    """[B x h x w] cells of the rescaled canvas maps that carry content."""
    cells: torch.Tensor
    """[B x 1 x 1 x 1] their number per map (at least 1)."""
    size: tuple[int, int]
    """The FFT size (`fft_size`)."""
    count: torch.Tensor
    """[B x H x W] overlapping valid cells per shift (at least 1)."""
    skipped: torch.Tensor
    """[B x H x W] true at the shifts that are not considered: below `min_overlap`, or aliased (`admissible`)."""


class ShiftGeometries:
    """`ShiftGeometry` per (valid cells, image-0 map shape, scale, min_overlap), the last `keep` kept.

    Why: the valid cells, their overlap counts (one forward and one inverse FFT per scale) and the shifts
    to skip depend on the image sizes and the rotation grid only, so a stream of same-sized pairs computes them
    once. Keyed by the masks' content, so a call's result never depends on earlier calls (the same values as
    computed afresh, bit for bit)."""

    def __init__(self, keep: int = 8) -> None:
        self.keep = keep
        self._held: dict[tuple, ShiftGeometry] = {}

    def get(
        self, valid1: torch.Tensor, shape0: tuple[int, int], scales: tuple[float, ...], min_overlap: float
    ) -> list[ShiftGeometry]:
        """The geometry of the canvas cells valid1 [B x h1 x w1] against an image-0 map of shape0 (h0, w0), one per
        scale (the masks hashed once for all of them)."""
        digest = hashlib.blake2b(valid1.numpy().tobytes(), digest_size=16).digest()
        found = []
        for scale in scales:
            key = (digest, tuple(valid1.shape), tuple(shape0), float(scale), float(min_overlap))
            if key not in self._held:
                if len(self._held) >= self.keep:
                    del self._held[next(iter(self._held))]  # the oldest
                self._held[key] = shift_geometry(valid1, shape0, scale, min_overlap)
            found.append(self._held[key])
        return found


def shift_geometry(
    valid1: torch.Tensor,
    shape0: tuple[int, int],
    scale: float,
    min_overlap: float,
    *,
    size: tuple[int, int] | None = None,
) -> ShiftGeometry:
    """`ShiftGeometry` of the canvas cells valid1 [B x h1 x w1] rescaled by scale against an image-0 map of shape0;
    size: the FFT size when the caller shares one across image-0 shapes (at least `fft_size`), else `fft_size`."""
    h0, w0 = shape0
    valid = rescaled_cells(valid1, scale)
    size = size or fft_size(shape0, valid.shape[1:], min_overlap)
    ones0 = torch.fft.rfft2(torch.ones(h0, w0), s=size).conj()
    # Overlap counts are whole numbers: rounded, the FFT's error (~3e-5) cannot decide a shift whose count
    # is exactly the threshold (3 of the 180 best shifts of a 512 px pair sat there; the FFT size flipped them).
    count = torch.fft.irfft2(torch.fft.rfft2(valid, s=size) * ones0[None], s=size).round()
    skipped = (count < min_overlap * h0 * w0) | ~admissible(size, shape0, valid.shape[1:], min_overlap)
    return ShiftGeometry(valid, cell_counts(valid), size, count.clamp(min=1), skipped)


def least_overlap(length0: int, min_overlap: float) -> int:
    """Cells of image 0 along one axis that any shift with `min_overlap` of its cells overlapped must cover:
    count >= f * h0 * w0 and count <= rows * w0 need rows >= f * h0 (rounded down, the safe side)."""
    return max(1, math.floor(min_overlap * length0 + 1e-9))


def fft_size(shape0, shape1, min_overlap: float) -> tuple[int, int]:
    """The circular correlation size (3-smooth, `fft_length`) at which every shift that can reach `min_overlap` has its
    exact linear-correlation value: n >= n0 + n1 - q per axis, q = `least_overlap` (the shifts that
    alias onto such a shift overlap nothing). The full linear size n0 + n1 - 1 costs a third more FFT work
    for a 32-cell image 0 (72 instead of 64 cells at scale 1.25); 61 = 32 + 29 is prime: 2-3x the time of 64."""
    return tuple(fft_length(n0 + n1 - least_overlap(n0, min_overlap)) for n0, n1 in zip(shape0, shape1, strict=True))


def admissible(size, shape0, shape1, min_overlap: float) -> torch.Tensor:
    """[H x W] true at the FFT indices of shifts d in [q - n0, n1 - q] per axis (the only ones that can reach
    `min_overlap`; index d mod n): the others hold aliased sums and are masked."""
    axes = []
    for n, n0, n1 in zip(size, shape0, shape1, strict=True):
        q, index = least_overlap(n0, min_overlap), torch.arange(n)
        axes.append((index <= n1 - q) | (index >= n + q - n0))
    return axes[0][:, None] & axes[1][None, :]


def fft_length(n: int) -> int:
    """The smallest 2^a 3^b >= n (n >= 1). Why no factor 5: torch's FFT of the node's [36 x 16] maps took 7.6 ms
    at 50 x 50 and 5.1-5.4 ms at 60 x 60, against 4.0 ms at 54 x 54 and 4.2-4.5 ms at 64 x 64 (2 threads)."""
    while True:
        m = n
        for p in (2, 3):
            while m % p == 0:
                m //= p
        if m == 1:
            return n
        n += 1
