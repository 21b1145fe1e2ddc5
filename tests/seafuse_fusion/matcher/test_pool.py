"""The verified pool: the best distinct fits (the polish seeds) and which fit is better."""

import numpy as np

from seafuse_fusion.matcher.geometry import FitStatus, HomographyResult
from seafuse_fusion.matcher.pipeline import MatchResult
from seafuse_fusion.matcher.pool import better, corners, distinct_best, distinct_indices


def _fit(tx: float, score: float, status=FitStatus.OK, inliers: int = 9) -> MatchResult:
    H = np.array([[1.0, 0.0, tx], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    hom = HomographyResult(H=H, status=status, inliers=np.ones(inliers, bool))
    empty = np.zeros((0, 2), np.float32)
    return MatchResult(empty, empty, np.zeros(0, np.float32), hom, verify_score=score)


def test_refinement_seeds_are_the_best_distinct_fits():
    pool = [
        _fit(0.0, 0.30),
        _fit(3.0, 0.35),
        _fit(50.0, 0.20),
        _fit(80.0, 0.90, FitStatus.DEGENERATE),
        _fit(20.0, 0.25),
    ]
    seeds = distinct_best(pool, 2, (320, 240))
    # 0.35 first; 0.30 is within 8 px of it; a degenerate fit is never a seed
    assert [s.verify_score for s in seeds] == [0.35, 0.25]
    assert [s.verify_score for s in distinct_best(pool, 5, (320, 240))] == [0.35, 0.25, 0.20]


def test_distinct_indices_keep_the_given_order_and_drop_near_repeats():
    shifts = [0.0, 7.9, 8.1, 0.5, 30.0]
    fits = [np.array([[1.0, 0.0, tx], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]) for tx in shifts]
    assert distinct_indices(fits, 10, (320, 240)) == [0, 2, 4]
    assert distinct_indices(fits, 2, (320, 240)) == [0, 2]
    np.testing.assert_allclose(corners(fits[4], (320, 240)), [[30, 0], [350, 0], [30, 240], [350, 240]])


def test_an_ok_fit_beats_any_other_then_the_score_then_the_inliers():
    assert better(_fit(0.0, 0.1), _fit(0.0, 0.9, FitStatus.DEGENERATE))
    assert better(_fit(0.0, 0.3), _fit(0.0, 0.2)) and not better(_fit(0.0, 0.2), _fit(0.0, 0.3))
    assert better(_fit(0.0, float("nan"), inliers=12), _fit(0.0, 0.5, inliers=9))  # unverified: most inliers
