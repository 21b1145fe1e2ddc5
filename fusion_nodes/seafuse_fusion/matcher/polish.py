"""Polish of the chosen fit: a pattern search of its similarity parameters on the dense CFOG score.

Why: the dense search (dense_search.py) lands on a grid of 10 deg, 5 scales and 8 px cells, and the
attention refinement of such a seed often returns a worse fit on the simulated pairs (its matches pull
the scale to 0.7-0.8, docs/history/matcher.md). The dense score itself is smooth near a right fit, so a
derivative-free coordinate search over (rotation, log scale, shift) about the fit's image-0 centre,
step sizes halved each round, climbs to its maximum in a few dozen evaluations at 128 px
(docs/history/matcher.md, "Polish"). A wrong seed stays wrong: the search is local.
The quadratic method (`method: quadratic`, the node default) sweeps all four +-steps about one point,
then also tries the vertex of the parabola through each parameter's three values: the vertex gives the
sub-step precision that more halving rounds otherwise buy, in fewer scores a seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from seafuse_common.config import require

POLISH_METHODS = ("coordinate", "quadratic")
"""`PolishConfig.method` values."""


@dataclass
class PolishConfig:
    """Pattern search of the chosen fit on the dense score (`matching.polish`)."""

    enabled: bool = True
    """Polish the chosen fit on the dense score, then publish guided matches (needs verify.enabled)."""
    method: str = "quadratic"
    """Pattern search: coordinate (trials kept as they improve) or quadratic (one sweep plus parabola vertices per round)."""
    first_round_repeats: int = 2
    """quadratic only: repeats of the first round while its best moved a full step, >= 0."""
    seeds: int = 1
    """Distinct fits polished; the full verifier picks among them, >= 1."""
    side: int = 128
    """Longer side of image 0 for the polish's score, px, >= 32."""
    max_evals: int = 40
    """Score evaluations per polish, >= 1."""
    rounds: int = 2
    """Step-halving rounds, >= 1."""
    rotation_step_deg: float = 4.0
    """First rotation step, deg, > 0."""
    scale_step: float = 0.04
    """First step of the log scale, > 0."""
    shift_step: float = 0.02
    """First shift step, fraction of image 1's longer side, > 0."""

    def validate(self) -> None:
        require(self.method in POLISH_METHODS, f"polish.method must be one of {POLISH_METHODS}, got {self.method!r}")
        require(self.first_round_repeats >= 0, "polish.first_round_repeats must be >= 0")
        require(self.seeds >= 1, "polish.seeds must be >= 1")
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
    """Trials of the search (the budget is checked between sweeps of 8, so up to `max_evals` + 7; for the
    quadratic method before each round of 9, never over `max_evals`); exact repeats are counted but not scored
    again."""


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
    """Search of T(params) @ H maximising score(T @ H), T a similarity about H(image-0 centre).

    H [3 x 3] maps image-0 px to image-1 px; size0 / size1: (w, h) of the images; score: H -> float,
    higher is better (the dense CFOG score); config.method picks the search (`coordinate_search` or
    `quadratic_search`).
    """
    H = np.asarray(H, np.float64)
    centre = H @ np.array([size0[0] / 2.0, size0[1] / 2.0, 1.0])
    centre = centre[:2] / centre[2]
    shift = config.shift_step * max(size1)
    steps = np.array([math.radians(config.rotation_step_deg), config.scale_step, shift, shift])
    trials = _MemoTrials(lambda params: float(score(similarity_about(centre, params) @ H)))
    search = quadratic_search if config.method == "quadratic" else coordinate_search
    params, best = search(trials, steps, config)
    out = similarity_about(centre, params) @ H
    return PolishResult(out / out[2, 2], best, trials.evaluations)


class _MemoTrials:
    """score(params) with exact repeats looked up: a repeat still counts as an evaluation, so the search path
    is the same as without the memo (the -step trial right after a +step move is the point just left, and
    later sweeps revisit points too: about a quarter of the coordinate search's trials)."""

    def __init__(self, score: Callable[[np.ndarray], float]) -> None:
        self._score, self._seen, self.evaluations = score, {}, 0

    def __call__(self, params: np.ndarray) -> float:
        key = tuple(params)
        if key not in self._seen:
            self._seen[key] = self._score(params)
        self.evaluations += 1
        return self._seen[key]


def coordinate_search(trials: _MemoTrials, steps: np.ndarray, config: PolishConfig) -> tuple[np.ndarray, float]:
    """(params [4], score) of the coordinate search: each round tries +-step on each parameter, keeps any
    improvement, repeats until none (or `max_evals`), then halves the steps [4]."""
    params = np.zeros(4)
    best = trials(params)
    for _ in range(config.rounds):
        improved = True
        while improved and trials.evaluations < config.max_evals:
            improved = False
            for k in range(4):
                for sign in (1.0, -1.0):
                    trial = params.copy()
                    trial[k] += sign * steps[k]
                    value = trials(trial)
                    if value > best:
                        best, params, improved = value, trial, True
        steps = steps / 2
    return params, best


def quadratic_search(trials: _MemoTrials, steps: np.ndarray, config: PolishConfig) -> tuple[np.ndarray, float]:
    """(params [4], score) of the quadratic search: each round scores the 8 +-step trials about the current
    point and the point at each parameter's parabola vertex (within +-1 step; toward the better side where the
    three values are not concave), keeps the best of the 10 points, then halves the steps [4]. The first round
    runs again at the same steps, up to `first_round_repeats` times, while its best point moved a full step in
    some parameter: the seed may be more than a step off."""
    params = np.zeros(4)
    best = trials(params)
    done, repeats = 0, 0
    while done < config.rounds and trials.evaluations + 9 <= config.max_evals:
        axial = []
        for k in range(4):
            for sign in (1.0, -1.0):
                axial.append(params.copy())
                axial[-1][k] += sign * steps[k]
        values = np.array([trials(trial) for trial in axial]).reshape(4, 2)  # [parameter x (+step, -step)]
        candidates = [(best, params), *zip(values.reshape(-1).tolist(), axial, strict=True)]
        offsets = _vertex_offsets(best, values[:, 0], values[:, 1])
        vertex = params + offsets * steps
        candidates.append((trials(vertex), vertex))
        winner = max(range(len(candidates)), key=lambda i: candidates[i][0])  # first of equals: the current point
        # A full step: an axial trial (1-8), or the vertex (9) clipped to one step in some parameter.
        full_step = winner <= 8 or bool(np.any(np.abs(offsets) == 1.0))
        moved_full_step = winner > 0 and full_step and candidates[winner][0] > best
        best, params = candidates[winner]
        if moved_full_step and done == 0 and repeats < config.first_round_repeats:
            repeats += 1
            continue
        steps, done = steps / 2, done + 1
    return params, best


def _vertex_offsets(centre: float, plus: np.ndarray, minus: np.ndarray) -> np.ndarray:
    """[4] offsets, in steps, of the vertex of each parabola through (-1, minus), (0, centre), (+1, plus),
    clipped to [-1, 1]; +-1 toward the better side where the values are not concave (no maximum inside)."""
    curvature = 2.0 * centre - plus - minus
    vertex = 0.5 * (plus - minus) / np.maximum(curvature, 1e-12)
    return np.clip(np.where(curvature > 1e-12, vertex, np.where(plus > minus, 1.0, -1.0)), -1.0, 1.0)
