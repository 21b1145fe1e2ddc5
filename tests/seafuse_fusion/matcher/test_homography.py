"""8-DOF stage after the similarity polish: a projective warp the similarity cannot express is recovered to
sub-pixel corners across a modality change, the refined fit is published only when the verifier's score rises,
and degenerate fits fall back to the similarity and are counted."""

import dataclasses

import cv2
import numpy as np
import pytest

from seafuse_common.config import ConfigError
from seafuse_fusion.matcher import homography
from seafuse_fusion.matcher.geometry import warp_points
from seafuse_fusion.matcher.homography import (
    FullHomographyConfig,
    FullHomographyRefiner,
    HomographyCounts,
    degenerate_against,
    refine_result,
)
from seafuse_fusion.matcher.matching_config import MatchingConfig
from seafuse_fusion.matcher.pipeline import CrossModalPipeline
from seafuse_fusion.matcher.polish import PolishConfig
from seafuse_fusion.matcher.result import MatchResult
from seafuse_fusion.matcher.sim_pairs import tidal_flat_pairs
from seafuse_fusion.matcher.verify import DenseVerifier, VerifyConfig

SIZE = (256, 192)
CORNERS = np.array([[0.0, 0.0], [SIZE[0], 0.0], [SIZE[0], SIZE[1]], [0.0, SIZE[1]]])
TRUTH = np.array([[0.95, 0.12, 12.0], [-0.08, 1.02, 8.0], [4e-4, -3e-4, 1.0]])
"""A projective warp (shear, anisotropic scale, perspective): about 16 px from its best similarity."""


def _scene(seed: int = 0) -> np.ndarray:
    """Blocky random texture with discs (edges in every direction), uint8 [h x w]."""
    rng = np.random.default_rng(seed)
    w, h = SIZE
    img = cv2.resize(rng.uniform(0, 255, (10, 12)).astype(np.float32), SIZE, interpolation=cv2.INTER_NEAREST)
    for _ in range(25):
        centre = (int(rng.integers(10, w - 10)), int(rng.integers(10, h - 10)))
        cv2.circle(img, centre, int(rng.integers(5, 22)), float(rng.uniform(0, 255)), -1)
    return cv2.GaussianBlur(img, (0, 0), 1.0).astype(np.uint8)


def _pair(H: np.ndarray = TRUTH) -> tuple[np.ndarray, np.ndarray]:
    """(image 0, image 1 = image 0 warped by H, contrast inverted and gamma-remapped: another modality)."""
    image0 = _scene()
    warped = cv2.warpPerspective(image0, H, SIZE, flags=cv2.INTER_LINEAR)
    return image0, (255 * (1 - warped / 255.0) ** 2.2).astype(np.uint8)


def _best_similarity(H: np.ndarray) -> np.ndarray:
    """The least-squares similarity of H over a grid of image 0: the best the 4-DOF polish could reach."""
    grid = np.stack(np.meshgrid(np.linspace(0, SIZE[0], 9), np.linspace(0, SIZE[1], 9)), -1).reshape(-1, 2)
    M, _ = cv2.estimateAffinePartial2D(grid, warp_points(H, grid), method=cv2.LMEDS)
    return np.vstack([M, [0.0, 0.0, 1.0]])


def _corner_error(H: np.ndarray, H_ref: np.ndarray) -> float:
    return float(np.linalg.norm(warp_points(H, CORNERS) - warp_points(H_ref, CORNERS), axis=1).max())


def _grey(image: np.ndarray) -> np.ndarray:
    return image.astype(np.float32) / 255


def test_refinement_recovers_a_projective_warp_the_similarity_cannot():
    image0, image1 = _pair()
    similarity = _best_similarity(TRUTH)
    config = FullHomographyConfig(enabled=True, sides=(128, 256), iterations=10)  # 16 px: 2 levels
    refined = FullHomographyRefiner(_grey(image0), _grey(image1), config, VerifyConfig()).refine(similarity)
    assert _corner_error(similarity, TRUTH) > 10.0
    assert _corner_error(refined, TRUTH) < 0.5
    assert refined[2, 2] == pytest.approx(1.0)
    verifier = DenseVerifier(image0, image1)
    assert verifier.score(refined) > verifier.score(similarity) + 0.2


def _result(H: np.ndarray, score: float) -> MatchResult:
    """A polished similarity result with matches on the true warp (30 exact, 10 far off)."""
    rng = np.random.default_rng(1)
    p0 = rng.uniform([0, 0], SIZE, (40, 2)).astype(np.float32)
    p1 = warp_points(TRUTH, p0).astype(np.float32)
    p1[30:] += 40.0
    fit = homography.inlier_fit(H, p0, p1, 3.0)  # as the guided matches count them
    result = MatchResult(p0, p1, np.ones(40, np.float32), fit, source="polish")
    result.verify_score = score
    return result


def _refine(result: MatchResult, refiner, verifier: DenseVerifier) -> MatchResult:
    return refine_result(result, refiner, verifier.score, size0=SIZE, size1=SIZE, threshold_px=3.0)


def test_refined_fit_is_published_with_its_inliers_and_error_only_when_the_score_rises():
    image0, image1 = _pair()
    verifier, similarity = DenseVerifier(image0, image1), _best_similarity(TRUTH)
    config = FullHomographyConfig(enabled=True, sides=(128, 256))
    refiner = FullHomographyRefiner(_grey(image0), _grey(image1), config, VerifyConfig())
    kept = _refine(_result(similarity, verifier.score(similarity)), refiner, verifier)
    assert kept.homography_outcome == "kept" and kept.model == "homography"
    assert _corner_error(kept.homography.H, TRUTH) < 0.5
    assert kept.homography.num_inliers == 30 and kept.homography.num_matches == 40
    assert kept.homography.reprojection_rmse_px < 0.5
    assert kept.verify_score == pytest.approx(verifier.score(kept.homography.H))
    # a similarity that already scores above anything the refinement finds stays published
    held = _refine(_result(similarity, 2.0), refiner, verifier)
    assert held.homography_outcome == "not_better" and held.model == "similarity"
    np.testing.assert_array_equal(held.homography.H, similarity)


class _FixedRefiner:
    """A refiner stub whose 8-DOF refinement is the given fit."""

    def __init__(self, H: np.ndarray, config: FullHomographyConfig) -> None:
        self.H, self.config = H, config

    def refine(self, start: np.ndarray) -> np.ndarray:
        return self.H


def test_a_fit_that_loses_guided_inliers_is_not_published():
    """Matches on the true warp: the truth holds all 30 inliers; a fit 6 px off holds none of them within 3 px,
    so with min_inlier_ratio it stays unpublished however well it scores."""
    off = np.array([[1, 0, 6.0], [0, 1, 0], [0, 0, 1]]) @ TRUTH
    always = lambda H: 1.0  # noqa: E731  (a score every candidate beats the similarity on)
    for ratio, outcome in ((0.0, "kept"), (0.5, "fewer_inliers")):
        config = FullHomographyConfig(enabled=True, min_inlier_ratio=ratio)
        result = refine_result(_result(TRUTH, 0.5), _FixedRefiner(off, config), always, size0=SIZE, size1=SIZE,
                               threshold_px=3.0)  # fmt: skip
        assert result.homography_outcome == outcome


def test_degenerate_fits_are_refused():
    similarity = _best_similarity(TRUTH)
    config = FullHomographyConfig(enabled=True)
    mirrored = similarity @ np.diag([-1.0, 1.0, 1.0]) @ np.array([[1, 0, -SIZE[0]], [0, 1, 0], [0, 0, 1.0]])
    shrunk = similarity @ np.array([[0.5, 0, 64], [0, 0.5, 48], [0, 0, 1.0]])  # a quarter of the area
    moved = np.array([[1, 0, 60.0], [0, 1, 0], [0, 0, 1]]) @ similarity  # 60 px off, beyond 0.15 x 256
    folded = np.array([[1, 0, 0], [0, 1, 0], [0.02, 0, 1.0]]) @ similarity  # the line at infinity crosses image 0
    for H in (mirrored, shrunk, moved, folded, np.full((3, 3), np.nan)):
        assert degenerate_against(H, similarity, SIZE, SIZE, config)
    assert not degenerate_against(TRUTH, similarity, SIZE, SIZE, config)


def test_degenerate_results_fall_back_to_the_similarity_and_are_counted(monkeypatch):
    """Through the node's pipeline: with every 8-DOF candidate mirrored, the published fit is the one of the
    pipeline without the stage, and the pipeline counts the fallback."""
    image0, image1 = _pair()
    config = dataclasses.replace(MatchingConfig(), threads=1, polish=PolishConfig(max_evals=12))
    plain = CrossModalPipeline(dataclasses.replace(config, full_homography=FullHomographyConfig(enabled=False)))
    plain = plain.match(image0, image1)
    staged = CrossModalPipeline(config)  # the node default: the stage on
    mirror = np.diag([-1.0, 1.0, 1.0])
    monkeypatch.setattr(FullHomographyRefiner, "refine", lambda self, H: H @ mirror)
    for _ in range(2):
        result = staged.match(image0, image1)
        assert result.homography_outcome == "degenerate" and result.model == "similarity"
        np.testing.assert_allclose(result.homography.H, plain.homography.H)
    assert staged.homography_counts.degenerate == 2 and staged.homography_counts.counts["kept"] == 0
    assert "homography" in result.stage_ms
    assert plain.homography_outcome == "off"


def test_counts_and_config_are_validated():
    counts = HomographyCounts()
    for outcome in ("kept", "kept", "degenerate"):
        counts.add(outcome)
    assert counts.counts == {"off": 0, "kept": 2, "not_better": 0, "fewer_inliers": 0, "degenerate": 1}
    assert counts.degenerate == 1
    assert set(counts.counts) == set(homography.OUTCOMES)
    for bad in (
        dict(sides=()),
        dict(sides=(16,)),
        dict(iterations=0),
        dict(min_gain=-0.1),
        dict(min_inlier_ratio=-0.5),
        dict(max_area_ratio=1.0),
        dict(max_shift=0.0),
    ):
        with pytest.raises(ConfigError):
            FullHomographyConfig(**bad).validate()
    with pytest.raises(ConfigError, match="full_homography"):
        MatchingConfig(full_homography=FullHomographyConfig(sides=(8,))).validate()


def test_tilted_camera_pairs_are_projective_and_leave_the_nadir_pairs_as_they_were():
    nadir = tidal_flat_pairs(2, seed=100)
    tilted = tidal_flat_pairs(2, seed=100, camera_tilt_deg=(20.0, 20.0))
    np.testing.assert_array_equal(nadir[0].H, tidal_flat_pairs(1, seed=100)[0].H)
    for flat, tilt in zip(nadir, tilted, strict=True):
        assert np.abs(tilt.H[2, :2]).max() > 3 * np.abs(flat.H[2, :2]).max()


@pytest.mark.parametrize("tracked", [True, False])
def test_tracked_pairs_run_the_stage_only_when_configured(tracked):
    image0, image1 = _pair()
    fh = FullHomographyConfig(tracked=tracked)
    pipeline = CrossModalPipeline(dataclasses.replace(MatchingConfig(), threads=1, full_homography=fh))
    result = pipeline.match_near(image0, image1, [_best_similarity(TRUTH)])
    assert ("homography" in result.stage_ms) == tracked
    assert (result.homography_outcome != "off") == tracked
    assert pipeline.homography_counts.counts["off"] == (0 if tracked else 1)


def test_the_monomial_images_are_the_pixel_coordinate_powers_and_read_only():
    h, w = 6, 10
    images = homography._monomial_images((h, w))
    ys, xs = np.mgrid[:h, :w].astype(np.float64)
    u, v = ((xs - (w - 1) / 2) / (w / 2)).reshape(-1), ((ys - (h - 1) / 2) / (w / 2)).reshape(-1)
    expected = np.stack([u**a * v**b for a, b in homography.MONOMIALS])
    assert images.shape == (15, h * w) and np.allclose(images, expected, atol=1e-6)
    assert not images.flags.writeable and homography._monomial_images((h, w)) is images
