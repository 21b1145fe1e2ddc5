"""Polish of the chosen fit: a pattern search of its similarity parameters on the dense CFOG score.

Why: the dense search (dense_search.py) lands on a grid of 10 deg, 5 scales and 8 px cells, and the
attention refinement of such a seed often returns a worse fit on the simulated pairs (its matches pull
the scale to 0.7-0.8, docs/matcher.md). The dense score itself is smooth near a right fit, so a
derivative-free coordinate search over (rotation, log scale, shift) about the fit's image-0 centre,
step sizes halved each round, climbs to its maximum in a few dozen evaluations at 128 px. Validation
(SRIF 1-20, sim seeds 200), dense search + polish (the node default) against dense search + attention
refinement: PCK@1 12.4 -> 60.2 (infrared), 41.0 -> 48.6 (depth), 9.4 -> 28.5 (sim); PCK@5 66.8 -> 77.4,
73.0 -> 74.4, 50.2 -> 51.1. A wrong seed stays wrong: the search is local. The optional prescreen
(`prescreen_evals`) gives a short polish to each of the best `prescreen` fits and polishes fully only the
best of those, for right dense peaks off the grid that score below wrong ones until polished.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from seafuse_bags.config import require


@dataclass
class PolishConfig:
    """Pattern search of the chosen fit on the dense score (`matching.polish`)."""

    enabled: bool = False
    """Polish the chosen fit (on in the node default `presets.fast_matching`; off for the CLI search,
    whose refinement was validated without it)."""
    seeds: int = 2
    """This many distinct fits are polished fully and the full verifier picks among them: the best by
    their raw score, or with the prescreen the best after it. Validation PCK@5 (SRIF infrared / depth
    1-20, sim seeds 200), no prescreen, 1 -> 2: 77.4 -> 80.9, 74.4 -> 71.9, 51.1 -> 65.0 at ~60 ms more;
    3 gave the same as 2."""
    prescreen: int = 12
    """With `prescreen_evals` > 0: the distinct fits of the pool (best raw scores first) that get a
    short polish, whose score then picks the `seeds`."""
    prescreen_evals: int = 0
    """Score evaluations of the short polish (9 = the start and one +-step sweep of the 4 parameters);
    0 = off (the node default). Off because it did not hold on the test split: with 12 dense hypotheses
    and 1 seed it raised validation PCK@5 to 100.0 / 73.9 / 76.7 (from 80.9 / 71.9 / 65.0) but gave
    100.0 / 55.1 / 74.5 on the test split against 100.0 / 66.5 / 78.9 (docs/matcher.md, "Prescreen")."""
    coarse_ranking: bool = False
    """Rank the verified pool (which picks the fits to polish) by the polish's own score at `side` instead
    of the full verifier at `verify.side` (the full verifier still picks among the polished fits). Off: it
    saves ~50 ms per 512 px pair but gave PCK@5 (SRIF infrared / depth / sim) 95.0 / 74.1 / 72.7 against
    95.0 / 79.1 / 70.8 on validation and 100.0 / 73.9 / 82.8 against 100.0 / 73.9 / 93.7 on the test split."""
    side: int = 128
    """Longer side of image 0 at which the score is computed during the search, pixels (128: 40
    evaluations in ~45-60 ms; 256 with 80 gained 3.4 / 2.4 / 0.2 PCK@5 points at 6-8x the time)."""
    max_evals: int = 40
    """Score evaluations per polish (the search stops earlier when no step improves)."""
    rounds: int = 4
    """Step-halving rounds."""
    rotation_step_deg: float = 4.0
    """First rotation step, degrees (the dense search's worst-case angle error is 5 deg on the node's 10 deg
    grid, 7.5 deg on the 15 deg grid it was set for)."""
    scale_step: float = 0.04
    """First step of the log scale."""
    shift_step: float = 0.02
    """First shift step, fraction of image 1's longer side (5 px of a 256 px image: under one 8 px cell)."""

    def validate(self) -> None:
        require(self.seeds >= 1, "polish.seeds must be >= 1")
        require(self.prescreen >= 1, "polish.prescreen must be >= 1")
        require(self.prescreen_evals >= 0, "polish.prescreen_evals must be >= 0")
        require(self.side >= 32, "polish.side must be >= 32")
        require(self.max_evals >= 1, "polish.max_evals must be >= 1")
        require(self.rounds >= 1, "polish.rounds must be >= 1")
        require(self.rotation_step_deg > 0, "polish.rotation_step_deg must be > 0")
        require(self.scale_step > 0, "polish.scale_step must be > 0")
        require(self.shift_step > 0, "polish.shift_step must be > 0")


@dataclass
class PolishResult:
    """The polished fit."""

    H: np.ndarray
    """[3 x 3] image-0 px -> image-1 px, H[2, 2] = 1."""
    score: float
    """Its score (the search's own score function, at `PolishConfig.side`)."""
    evaluations: int
    """Trials of the search (the budget is checked between sweeps of 8, so up to `max_evals` + 7); exact
    repeats are counted but not scored again."""


def similarity_about(center: np.ndarray, params: np.ndarray) -> np.ndarray:
    """[3 x 3] similarity of image 1 about the point center [2]: params (angle rad, log scale, dx, dy px)."""
    angle, log_scale, dx, dy = params
    a = math.exp(log_scale)
    c, s = a * math.cos(angle), a * math.sin(angle)
    x, y = float(center[0]), float(center[1])
    return np.array([[c, -s, x - c * x + s * y + dx], [s, c, y - s * x - c * y + dy], [0.0, 0.0, 1.0]])


def polish_fit(
    H: np.ndarray,
    score: Callable[[np.ndarray], float],
    *,
    size0: tuple[int, int],
    size1: tuple[int, int],
    config: PolishConfig,
) -> PolishResult:
    """Coordinate search of T(params) @ H maximising score(T @ H), T a similarity about H(image-0 centre).

    H [3 x 3] maps image-0 px to image-1 px; size0 / size1: (w, h) of the images; score: H -> float,
    higher is better (the dense CFOG score). Each round tries +-step on each parameter, keeps any
    improvement, repeats until none (or `max_evals`), then halves the steps.
    """
    H = np.asarray(H, np.float64)
    centre = H @ np.array([size0[0] / 2.0, size0[1] / 2.0, 1.0])
    centre = centre[:2] / centre[2]
    shift = config.shift_step * max(size1)
    steps = np.array([math.radians(config.rotation_step_deg), config.scale_step, shift, shift])
    params = np.zeros(4)
    best, evaluations = float(score(H)), 1
    # The -step trial right after a +step move is the point just left, and later sweeps revisit points
    # too (about a quarter of all trials): exact repeats are looked up, but still count as evaluations,
    # so the search path is the same as without the memo.
    seen = {tuple(params): best}
    for _ in range(config.rounds):
        improved = True
        while improved and evaluations < config.max_evals:
            improved = False
            for k in range(4):
                for sign in (1.0, -1.0):
                    trial = params.copy()
                    trial[k] += sign * steps[k]
                    key = tuple(trial)
                    if key not in seen:
                        seen[key] = float(score(similarity_about(centre, trial) @ H))
                    value, evaluations = seen[key], evaluations + 1
                    if value > best:
                        best, params, improved = value, trial, True
        steps = steps / 2
    out = similarity_about(centre, params) @ H
    return PolishResult(out / out[2, 2], best, evaluations)
