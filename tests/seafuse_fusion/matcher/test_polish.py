"""Polish of the chosen fit: the pattern search climbs a known optimum, the similarity is about the
given point, a real coarse seed is pulled onto the ground truth by the CFOG score, and the node's fast
configuration publishes the polished fit with guided matches."""

import math

import numpy as np
import pytest

from seafuse_common.config import ConfigError
from seafuse_fusion.matcher import polish
from seafuse_fusion.matcher.data import load_pair
from seafuse_fusion.matcher.geometry import FitStatus, pck, warp_points
from seafuse_fusion.matcher.matching_config import MatchingConfig
from seafuse_fusion.matcher.pipeline import CrossModalPipeline
from seafuse_fusion.matcher.polish import PolishConfig, polish_fit, similarity_about
from seafuse_fusion.matcher.verify import DenseVerifier, VerifyConfig
from tests.helpers import data_path, requires_data

SIZE = (256, 192)
CORNERS = np.array([[0.0, 0.0], [SIZE[0], 0.0], [0.0, SIZE[1]], [SIZE[0], SIZE[1]]])


def _similarity(deg: float, scale: float, tx: float, ty: float) -> np.ndarray:
    c, s = scale * math.cos(math.radians(deg)), scale * math.sin(math.radians(deg))
    return np.array([[c, -s, tx], [s, c, ty], [0.0, 0.0, 1.0]])


def _corner_error(H: np.ndarray, H_ref: np.ndarray) -> float:
    return float(np.abs(warp_points(H, CORNERS) - warp_points(H_ref, CORNERS)).max())


def test_similarity_about_keeps_its_centre_and_composes_angle_and_scale():
    centre = np.array([40.0, -12.0])
    T = similarity_about(centre, np.array([math.radians(30.0), math.log(1.5), 0.0, 0.0]))
    np.testing.assert_allclose(T @ np.array([*centre, 1.0]), [*centre, 1.0], atol=1e-12)
    assert math.isclose(math.hypot(T[0, 0], T[1, 0]), 1.5) and math.isclose(math.atan2(T[1, 0], T[0, 0]), math.pi / 6)
    shifted = similarity_about(centre, np.array([0.0, 0.0, 3.0, -4.0]))
    np.testing.assert_allclose(shifted[:2, 2], [3.0, -4.0], atol=1e-12)


def test_polish_climbs_to_the_optimum_of_a_smooth_score():
    truth = _similarity(-20.0, 0.9, 30.0, 12.0)
    seed = _similarity(-26.0, 0.95, 36.0, 8.0)  # a dense-search-grid error: 6 deg, 5 % scale, 7 px

    def score(H):
        return -_corner_error(H, truth)

    config = PolishConfig(method="coordinate", max_evals=200, rounds=8)
    result = polish_fit(seed, score, size0=SIZE, size1=SIZE, config=config)
    assert _corner_error(seed, truth) > 20.0
    assert _corner_error(result.H, truth) < 1.5
    assert result.evaluations <= config.max_evals + 8  # the budget is checked between sweeps of 8 trials
    assert result.H[2, 2] == 1.0 and math.isclose(result.score, score(result.H))
    # with too few evaluations it stops early but never ends worse than the seed
    short = polish_fit(seed, score, size0=SIZE, size1=SIZE, config=PolishConfig(method="coordinate", max_evals=5))
    assert _corner_error(short.H, truth) <= _corner_error(seed, truth)


def test_polish_scores_each_trial_point_once(monkeypatch):
    """The -step trial right after a +step move returns to the point just left: it is looked up, not
    scored again, and still counts as an evaluation (so the search path is the one without the memo).
    The seed is scored as the zero similarity about its centre (the identity, so score(seed) itself)."""
    truth = _similarity(-20.0, 0.9, 30.0, 12.0)
    built = []  # the params of every similarity the search builds: one per scored trial, one for the result
    monkeypatch.setattr(polish, "similarity_about", lambda c, p: built.append(tuple(p)) or similarity_about(c, p))
    scores = []

    def score(H):
        scores.append(-_corner_error(H, truth))
        return scores[-1]

    config = PolishConfig(method="coordinate", max_evals=200, rounds=8)
    result = polish_fit(_similarity(-26.0, 0.95, 36.0, 8.0), score, size0=SIZE, size1=SIZE, config=config)
    trials = built[:-1]  # the seed (the zero similarity), then one per scored trial
    assert len(scores) == len(trials) and trials[0] == (0.0, 0.0, 0.0, 0.0)
    assert len(set(trials)) == len(trials)  # none scored twice
    assert len(scores) < 0.9 * result.evaluations  # repeats exist and were skipped
    assert _corner_error(result.H, truth) < 1.5 and result.score == max(scores)


def test_quadratic_search_reaches_a_smooth_optimum_in_fewer_evaluations():
    """On a smooth score (minus the squared corner error) the vertex trials reach sub-step precision: two
    quadratic rounds end much closer to the optimum than the coordinate search given the same evaluations
    (measured 0.03 px in 37 evaluations; 1.5 px for the coordinate search in 41)."""
    truth = _similarity(-20.0, 0.9, 30.0, 12.0)
    seed = _similarity(-26.0, 0.95, 36.0, 8.0)

    def score(H):
        return -float(np.sum((warp_points(H, CORNERS) - warp_points(truth, CORNERS)) ** 2))

    quadratic = PolishConfig(method="quadratic", rounds=2)
    result = polish_fit(seed, score, size0=SIZE, size1=SIZE, config=quadratic)
    assert result.evaluations <= 1 + 9 * (quadratic.rounds + quadratic.first_round_repeats)  # rounds of 9 trials
    coordinate_config = PolishConfig(method="coordinate", max_evals=result.evaluations, rounds=4)
    coordinate = polish_fit(seed, score, size0=SIZE, size1=SIZE, config=coordinate_config)
    assert coordinate.evaluations >= result.evaluations - 1
    assert _corner_error(seed, truth) > 20.0
    assert _corner_error(result.H, truth) < 0.25 * _corner_error(coordinate.H, truth)
    assert _corner_error(result.H, truth) < 0.1
    assert result.H[2, 2] == 1.0 and math.isclose(result.score, score(result.H))
    # a budget below one round of 9 leaves the seed as it is
    short = polish_fit(seed, score, size0=SIZE, size1=SIZE, config=PolishConfig(method="quadratic", max_evals=9))
    assert short.evaluations == 1 and np.allclose(short.H, seed / seed[2, 2])


def test_vertex_offsets_of_the_quadratic_search():
    centre = 0.0
    offsets = [0.3, -0.6, 0.0]  # the maxima of -(x - a)^2 sampled at -1, 0, +1
    plus = np.array([-((1 - a) ** 2) + a**2 for a in offsets] + [1.0])
    minus = np.array([-((-1 - a) ** 2) + a**2 for a in offsets] + [2.0])
    found = polish._vertex_offsets(centre, plus, minus)  # centre value -a^2 shifted to 0 by the + a^2
    np.testing.assert_allclose(found[:3], offsets, atol=1e-12)
    assert found[3] == -1.0  # not concave (both neighbours above the centre): a full step to the better side
    far = polish._vertex_offsets(0.0, np.array([2.6, -1, -1, -1]), np.array([-4.6, -1, -1, -1]))
    assert far[0] == 1.0 and far[1] == 0.0  # the vertex of -(x - 1.8)^2 + 1.8^2 is clipped to one step


def test_polish_config_is_validated():
    for bad in (
        dict(method="newton"),
        dict(first_round_repeats=-1),
        dict(seeds=0),
        dict(side=16),
        dict(max_evals=0),
        dict(rounds=0),
        dict(rotation_step_deg=0.0),
        dict(shift_step=-1.0),
    ):
        with pytest.raises(ConfigError):
            PolishConfig(**bad).validate()
    with pytest.raises(ConfigError, match="polish"):
        MatchingConfig(
            search="rotations", polish=PolishConfig(enabled=True), verify=VerifyConfig(enabled=False)
        ).validate()


INFRARED = data_path("srif/Optical-Infrared")
needs_srif = requires_data("srif/Optical-Infrared/gt_19.txt")


def _pck5(H, sample) -> float:
    return pck(H, sample.H, size0=sample.image0.shape[1::-1], size1=sample.image1.shape[1::-1])["pck5"]


@needs_srif
@pytest.mark.parametrize("method", ["coordinate", "quadratic"])
def test_polish_pulls_a_coarse_real_seed_onto_the_ground_truth(method):
    """SRIF infrared pair 19 (training split): the GT disturbed by a dense-search-grid error (7 deg, 6 %
    scale, 2.5 % shift) scores low; the CFOG pattern search at 128 px brings it back (measured PCK@5
    37.0 -> 94.75 coordinate, 4 rounds; quadratic, 2 rounds: -> 92.5; the basin is local: 7 deg with a
    0.94 scale and 3 % shift stays at 27)."""
    sample = load_pair(INFRARED, 19)
    size0, size1 = sample.image0.shape[1::-1], sample.image1.shape[1::-1]
    gt = np.asarray(sample.H, np.float64)
    centre = warp_points(gt, np.array([[size0[0] / 2, size0[1] / 2]]))[0]
    shift = 0.025 * max(size1)
    seed = similarity_about(centre, np.array([math.radians(7.0), math.log(1.06), shift, -shift])) @ gt
    config = PolishConfig(enabled=True, method=method, rounds=4 if method == "coordinate" else 2)
    verifier = DenseVerifier(sample.image0, sample.image1, VerifyConfig(side=config.side, sigma_px=1.5, harmonics=0))
    result = polish_fit(seed, verifier.score, size0=size0, size1=size1, config=config)
    assert _pck5(seed, sample) < 45.0
    assert _pck5(result.H, sample) > 85.0
    assert result.score > verifier.score(seed)


@needs_srif
def test_fast_configuration_publishes_the_polished_fit_with_guided_matches():
    sample = load_pair(INFRARED, 19)
    result = CrossModalPipeline(MatchingConfig()).match(sample.image0, sample.image1)
    fit = result.homography
    assert result.source == "polish" and fit.status == FitStatus.OK
    assert _pck5(fit.H, sample) > 90.0
    assert len(result.kpts0) == len(result.kpts1) == len(result.scores) == fit.num_matches > 0
    assert 0 < fit.num_inliers <= fit.num_matches
    err = np.linalg.norm(warp_points(fit.H, result.kpts0[fit.inliers]) - result.kpts1[fit.inliers], axis=1)
    assert math.isclose(fit.reprojection_rmse_px, float(np.sqrt(np.mean(err**2))), rel_tol=1e-4)
    assert -1.0 <= result.verify_score <= 1.0
