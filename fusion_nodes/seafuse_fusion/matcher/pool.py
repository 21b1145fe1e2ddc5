"""The verified pool of fits (pipeline.py): which fit is better, and the best fits that differ."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .geometry import FitStatus, warp_points

if TYPE_CHECKING:
    from .result import MatchResult

DISTINCT_PX = 8.0
"""Fits differ by more than this at some image-0 corner (input pixels of image 1)."""


def corners(H: np.ndarray, size0: tuple[int, int]) -> np.ndarray:
    """Image-0 corners [4 x 2] mapped by H."""
    w, h = size0
    return warp_points(H, np.array([[0.0, 0.0], [w, 0.0], [0.0, h], [w, h]]))


def distinct_best(pool: list[MatchResult], count: int, size0: tuple[int, int]) -> list[MatchResult]:
    """The `count` best-scored OK fits of the pool that differ pairwise (DISTINCT_PX at some corner)."""
    ranked = [r for r in pool if r.homography.status == FitStatus.OK and np.isfinite(r.verify_score)]
    ranked.sort(key=lambda r: -r.verify_score)  # stable: ties keep the search order
    return [ranked[i] for i in distinct_indices([r.homography.H for r in ranked], count, size0)]


def distinct_indices(fits: list[np.ndarray], count: int, size0: tuple[int, int]) -> list[int]:
    """Indices of the first `count` fits [3 x 3] (in the given order) that differ pairwise by more than
    DISTINCT_PX at some image-0 corner."""
    chosen, kept = [], []
    for index, H in enumerate(fits):
        c = corners(H, size0)
        if all(np.abs(c - other).max() > DISTINCT_PX for other in kept):
            chosen.append(index)
            kept.append(c)
            if len(chosen) == count:
                break
    return chosen


def better(a: MatchResult, b: MatchResult) -> bool:
    """An OK fit beats any other status; then the higher dense score (when verified), then more inliers."""
    a_ok, b_ok = a.homography.status == FitStatus.OK, b.homography.status == FitStatus.OK
    if a_ok != b_ok:
        return a_ok
    if a_ok and np.isfinite(a.verify_score) and np.isfinite(b.verify_score) and a.verify_score != b.verify_score:
        return a.verify_score > b.verify_score
    return a.homography.num_inliers > b.homography.num_inliers
