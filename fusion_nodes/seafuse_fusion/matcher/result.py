"""`MatchResult`: what a match returns (pipeline.py, tracking.py, the classical baselines)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .geometry import HomographyResult


@dataclass
class MatchResult:
    """Matches in input pixel coordinates (image 0 -> image 1) and the fitted homography."""

    kpts0: np.ndarray
    """[N x 2] pixels of image 0."""
    kpts1: np.ndarray
    """[N x 2] pixels of image 1."""
    scores: np.ndarray
    """[N] assignment probabilities in [0, 1]."""
    homography: HomographyResult
    rotation_deg: float = 0.0
    """Rotation of image 1 under which the best fit was found."""
    ms: float = 0.0
    """Wall time of `match`, milliseconds."""
    verify_score: float = float("nan")
    """Dense CFOG score of the chosen fit in [-1, 1] (nan when verification is off)."""
    source: str = ""
    """Match source of the chosen fit: one of SOURCES, "dense" for a dense-search peak (no matches), or
    "polish" for a polished fit (its matches: mutual nearest neighbours on the canvas it aligns), "tracked" for
    the polished previous fit of a stream (tracking.py)."""
    alternatives: list[np.ndarray] = field(default_factory=list)
    """The other polished fits [3 x 3] (input px 0 -> 1), best score first, that the chosen one beat (the other
    polish starts: `polish.seeds` - 1 without prior fits; tracking.py follows them too)."""
    model: str = "similarity"
    """Motion model of the published fit: similarity (4 DOF) or homography (8 DOF, homography.py)."""
    homography_outcome: str = "off"
    """The 8-DOF stage's outcome (`homography.OUTCOMES`): off, kept, not_better or degenerate."""
    stage_ms: dict[str, float] = field(default_factory=dict)
    """Wall time of each stage of the call, milliseconds (`stages.STAGES`; only the stages that ran)."""
