"""Tracking the fit along a stream of pairs: on a rigid mount the camera -> ambient homography of one pair is
close to the previous pair's, so a pair can start from that fit instead of searching.

Why: the full search (dense correlation over 36 rotations x 5 scales, 10 verified peaks, two polishes) costs
225-345 ms per 512 px pair on 2 cores, over the 150 ms budget of issue 5; polishing the previous fit alone
(`CrossModalPipeline.match_near`) skips the search. The tracked fit is kept only while its dense CFOG score
stays near the score of the last full search's fit; otherwise (a mount knock, a new scene, a wrong lock) the
pair is searched in full, and the tracked fit competes with the search's fits on the same full-size score.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from seafuse_common.config import require

from .geometry import FitStatus
from .pipeline import CrossModalPipeline
from .polish import POLISH_METHODS, PolishConfig
from .pool import distinct_indices
from .result import MatchResult
from .stages import add_stages


@dataclass
class TrackingConfig:
    """Start each pair from the previous pair's fit (`matching` searches only when that fails)."""

    enabled: bool = True
    """Track the fit from pair to pair (false: every pair is searched in full, as an independent pair)."""
    min_score_ratio: float = 0.7
    """A tracked fit is kept while its dense score is >= this x the last full search's, (0, 1]."""
    min_score: float = 0.05
    """...and >= this dense score, [-1, 1)."""
    full_every: int = 5
    """A full search at least every this many pairs, the tracks competing; 0 = only when tracking fails."""
    polish_rounds: int = 2
    """Step-halving rounds of the tracks' polish, >= 1."""
    polish_max_evals: int = 20
    """Score evaluations per track, >= 1."""
    polish_method: str = "coordinate"
    """Pattern search of the tracks' polish (polish.method values)."""
    rotation_step_deg: float = 1.0
    """First rotation step of the tracks' polish, degrees."""
    scale_step: float = 0.01
    """First log-scale step of the tracks' polish."""
    shift_step: float = 0.005
    """First shift step of the tracks' polish, fraction of image 1's longer side."""

    def track_polish(self, search: PolishConfig) -> PolishConfig:
        """The tracks' polish: the search's (`matching.polish`) with this section's steps, rounds and budget."""
        return dataclasses.replace(
            search, enabled=True, method=self.polish_method, rounds=self.polish_rounds, max_evals=self.polish_max_evals,
            rotation_step_deg=self.rotation_step_deg, scale_step=self.scale_step, shift_step=self.shift_step,
        )  # fmt: skip

    def validate(self) -> None:
        require(0 < self.min_score_ratio <= 1, "tracking.min_score_ratio must be in (0, 1]")
        require(-1 <= self.min_score < 1, "tracking.min_score must be in [-1, 1)")
        require(self.full_every >= 0, "tracking.full_every must be >= 0")
        require(self.polish_rounds >= 1, "tracking.polish_rounds must be >= 1")
        require(self.polish_method in POLISH_METHODS, f"tracking.polish_method must be one of {POLISH_METHODS}")
        require(self.polish_max_evals >= 1, "tracking.polish_max_evals must be >= 1")
        require(
            min(self.rotation_step_deg, self.scale_step, self.shift_step) > 0,
            "tracking.rotation_step_deg, scale_step and shift_step must be > 0",
        )


@dataclass
class TrackedMatch:
    """One pair's published fit and how it was found."""

    result: MatchResult
    searched: bool
    """A full search ran for this pair."""
    ms: float
    """Wall time of the pair: the tracked polish plus the search when one ran, milliseconds."""
    stage_ms: dict[str, float] = field(default_factory=dict)
    """The pair's wall time per stage (`stages.STAGES`), milliseconds: the tracked polish's and the search's summed."""

    @property
    def tracked(self) -> bool:
        """The fit is the polished previous fit: no search ran."""
        return not self.searched


class FitTracker:
    """`match(image0, image1)` -> TrackedMatch for the next pair of a stream; `reset()` forgets the stream.

    State (the tracks, the reference score, the pairs since the last search) lives in attributes, so a replay
    of the same pairs in the same order gives the same fits.
    """

    def __init__(self, pipeline: CrossModalPipeline, config: TrackingConfig | None = None) -> None:
        self.pipeline = pipeline
        self.config = config or TrackingConfig()
        self.config.validate()
        require(
            not self.config.enabled or pipeline.config.polish.enabled, "tracking.enabled needs matching.polish.enabled"
        )
        self._polish = self.config.track_polish(pipeline.config.polish)
        self.reset()

    def reset(self) -> None:
        """Forget the stream (a time jump, other image sizes): the next pair is searched in full."""
        self.tracks: list[np.ndarray] = []
        """[3 x 3] fits (input px of image 0 -> image 1) of the previous pair: its published fit, then the other
        polished fits it beat (`MatchResult.alternatives`), so that a right fit that lost once can win later; at
        most `matching.polish.seeds` distinct ones."""
        self.reference_score = float("nan")
        """Dense score of the last full search's published fit."""
        self.since_search = 0
        """Pairs published since the last full search."""
        self._sizes: tuple | None = None

    def match(self, image0: np.ndarray, image1: np.ndarray) -> TrackedMatch:
        """The fit of the stream's next pair: the polished tracks when they pass the score tests, else a full
        search whose polish starts from the tracks too (so they compete on the full verifier's score)."""
        sizes = (image0.shape[:2], image1.shape[:2])
        if sizes != self._sizes:
            self.reset()
            self._sizes = sizes
        priors, spent, spent_stages = self.tracks, 0.0, {}
        if self.config.enabled and self.tracks and not self._search_due():
            tracked = self.pipeline.match_near(image0, image1, self.tracks, polish=self._polish)
            tracked.source = "tracked"
            if self._holds(tracked):
                return self._publish(TrackedMatch(tracked, searched=False, ms=tracked.ms, stage_ms=tracked.stage_ms))
            priors, spent, spent_stages = [tracked.homography.H, *tracked.alternatives], tracked.ms, tracked.stage_ms
        searched = self.pipeline.match(image0, image1, prior_fits=priors if self.config.enabled else [])
        self.reference_score = searched.verify_score
        self.since_search = 0
        stages = add_stages(spent_stages, searched.stage_ms)
        return self._publish(TrackedMatch(searched, searched=True, ms=searched.ms + spent, stage_ms=stages))

    def _holds(self, tracked: MatchResult) -> bool:
        """The tracked fit passes the score tests."""
        score, cfg = tracked.verify_score, self.config
        return (
            tracked.homography.status == FitStatus.OK
            and np.isfinite(score)
            and score >= cfg.min_score
            and score >= cfg.min_score_ratio * self.reference_score
        )

    def _search_due(self) -> bool:
        return self.config.full_every > 0 and self.since_search + 1 >= self.config.full_every

    def _publish(self, match: TrackedMatch) -> TrackedMatch:
        fit, score = match.result.homography, match.result.verify_score
        # A fit that would fail the tracked fit's absolute test is not tracked: its polish would be spent on every
        # pair before the search (a scene the matcher finds nothing in, e.g. an uncropped 16-ring panorama).
        trackable = fit.status == FitStatus.OK and np.isfinite(score) and score >= self.config.min_score
        fits = [fit.H, *match.result.alternatives] if trackable else []
        size0 = self._sizes[0][::-1]
        self.tracks = [fits[i].copy() for i in distinct_indices(fits, self.pipeline.config.polish.seeds, size0)]
        self.since_search += 0 if match.searched else 1
        return match
