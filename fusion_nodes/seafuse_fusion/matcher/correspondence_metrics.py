"""Correspondence accuracy (issue 38): the error of each published correspondence in pixels of the ambient image
against its ground truth (`ground_truth.py`), precision at 1 / 3 / 5 px (the fraction of the scorable published
correspondences within that error) and the number of correct (<= 3 px) correspondences per pair. Plain NumPy."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .ground_truth import GroundTruth

THRESHOLDS_PX = (1.0, 3.0, 5.0)
"""Precision thresholds, pixels of the ambient image."""
CORRECT_PX = 3.0
"""A correspondence within this error of its ground truth is correct."""


def correspondence_errors(*, kpts1: np.ndarray, truth: GroundTruth, wrap_width: int | None = None) -> np.ndarray:
    """[N] distance of published ambient pixels `kpts1` [N x 2] to the ground truth, pixels (NaN unscorable);
    wrap_width: the columns of a panorama, whose u wraps around (a panorama's seam is no error).

    Raises:
        ValueError: kpts1 and the ground truth differ in length.
    """
    kpts1 = np.asarray(kpts1, np.float64).reshape(-1, 2)
    if len(kpts1) != len(truth.uv):
        raise ValueError(f"{len(kpts1)} correspondences but {len(truth.uv)} ground-truth points")
    delta = kpts1 - truth.uv
    if wrap_width:
        delta[:, 0] = (delta[:, 0] + wrap_width / 2) % wrap_width - wrap_width / 2
    return np.where(truth.scorable, np.linalg.norm(delta, axis=1), np.nan)


@dataclass
class PairScore:
    """One pair's published correspondences against ground truth."""

    matches: int
    """Published correspondences."""
    no_depth: int
    """Unscorable: no valid camera depth at the image-0 point."""
    outside: int
    """Unscorable: the true position lies outside the ambient image."""
    errors: np.ndarray
    """[scorable] errors of the scorable correspondences, pixels."""
    inlier: np.ndarray
    """[scorable] bool: the correspondence is flagged an inlier of the published fit (`Correspondences.inliers`)."""

    @property
    def scorable(self) -> int:
        return len(self.errors)

    @property
    def correct(self) -> int:
        """Correspondences within CORRECT_PX of their ground truth."""
        return int(np.sum(self.errors <= CORRECT_PX))


def score_pair(*, kpts1: np.ndarray, truth: GroundTruth, inliers: np.ndarray | None = None,
               wrap_width: int | None = None) -> PairScore:  # fmt: skip
    """Score one pair's published ambient pixels `kpts1` [N x 2] against their ground truth; inliers: [N] the
    published inlier flags (None: all False)."""
    errors = correspondence_errors(kpts1=kpts1, truth=truth, wrap_width=wrap_width)
    flags = np.zeros(len(errors), bool) if inliers is None else np.asarray(inliers, bool).reshape(-1)
    if len(flags) != len(errors):
        flags = np.zeros(len(errors), bool)  # a fit without per-match flags (a failed fit)
    keep = truth.scorable
    return PairScore(matches=len(errors), no_depth=int(np.sum(~truth.has_depth)),
                     outside=int(np.sum(truth.has_depth & ~truth.inside)), errors=errors[keep], inlier=flags[keep])  # fmt: skip


def summarize(scores: list[PairScore], thresholds: tuple[float, ...] = THRESHOLDS_PX) -> dict:
    """Precision at each threshold in % of all scorable correspondences of all pairs (pooled), correct
    correspondences per pair (mean and minimum; a pair without correspondences counts 0) and the counts; the
    same precision over the correspondences flagged inliers (inlier_precision*)."""
    errors = np.concatenate([s.errors for s in scores]) if scores else np.zeros(0)
    flagged = np.concatenate([s.errors[s.inlier] for s in scores]) if scores else np.zeros(0)
    out = {f"precision{t:g}": _percent(errors <= t) for t in thresholds}
    out.update({f"inlier_precision{t:g}": _percent(flagged <= t) for t in thresholds})
    correct = [s.correct for s in scores]
    out.update(
        correct_per_pair=float(np.mean(correct)) if scores else 0.0,
        min_correct=int(min(correct)) if scores else 0,
        pairs=len(scores),
        matches=int(sum(s.matches for s in scores)),
        scorable=len(errors),
        scorable_inliers=len(flagged),
        no_depth=int(sum(s.no_depth for s in scores)),
        outside=int(sum(s.outside for s in scores)),
        median_error_px=float(np.median(errors)) if len(errors) else float("nan"),
    )
    return out


def _percent(hits: np.ndarray) -> float:
    return float(100.0 * np.mean(hits)) if len(hits) else 0.0
