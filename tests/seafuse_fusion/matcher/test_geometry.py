import numpy as np
import pytest

from seafuse_fusion.matcher.geometry import (
    FitStatus,
    estimate_homography,
    estimate_similarity,
    is_degenerate,
    pck,
    to_homography,
    warp_points,
)


def _homography(rng, deg=30.0, scale=1.3):
    a = np.radians(deg)
    return np.array(
        [[scale * np.cos(a), -scale * np.sin(a), 40], [scale * np.sin(a), scale * np.cos(a), -10], [1e-4, -5e-5, 1]]
    )


def test_pck_ground_truth_scores_100():
    H = _homography(np.random.default_rng(0))
    out = pck(H, H, size0=(512, 288), size1=(512, 288))
    assert out["pck1"] == out["pck3"] == out["pck5"] == 100.0
    assert out["mean_err_px"] == pytest.approx(0.0, abs=1e-9)


def test_pck_known_offset_thresholds():
    H = np.eye(3)
    shifted = np.array([[1, 0, 10.0], [0, 1, 0], [0, 0, 1]])  # 10 px = 3.9 % of 256
    out = pck(shifted, H, size0=(256, 256), size1=(256, 256))
    assert out == {"pck1": 0.0, "pck3": 0.0, "pck5": 100.0, "mean_err_px": pytest.approx(10.0)}
    assert pck(None, H, size0=(256, 256), size1=(256, 256))["pck5"] == 0.0


def test_affine_gt_accepted():
    A = np.array([[0.8, 0.6, -35.0], [-0.6, 0.8, 183.0]])
    assert to_homography(A).shape == (3, 3)
    assert pck(to_homography(A), A, size0=(512, 288), size1=(512, 288))["pck1"] == 100.0
    with pytest.raises(ValueError):
        to_homography(np.eye(2))


def test_estimate_homography_recovers_transform_with_outliers():
    rng = np.random.default_rng(1)
    H = _homography(rng)
    p0 = rng.uniform(0, 256, (200, 2))
    p1 = warp_points(H, p0) + rng.normal(0, 0.3, (200, 2))
    p1[:60] = rng.uniform(0, 256, (60, 2))  # 30 % outliers
    fit = estimate_homography(p0, p1, size0=(256, 256))
    assert fit.status == FitStatus.OK
    assert fit.inliers[60:].mean() > 0.95 and fit.inliers[:60].mean() < 0.1
    assert fit.reprojection_rmse_px < 1.0
    assert pck(fit.H, H, size0=(256, 256), size1=(256, 256))["pck1"] == 100.0
    again = estimate_homography(p0, p1, size0=(256, 256))
    np.testing.assert_array_equal(again.H, fit.H)  # seeded: repeatable


def test_status_too_few_and_degenerate():
    fit = estimate_homography(np.zeros((3, 2)), np.zeros((3, 2)), size0=(100, 100))
    assert fit.status == FitStatus.TOO_FEW_MATCHES and fit.num_matches == 3
    mirror = np.diag([-1.0, 1.0, 1.0])
    assert is_degenerate(mirror, (100, 100))
    assert is_degenerate(np.diag([20.0, 20.0, 1.0]), (100, 100))
    assert not is_degenerate(np.eye(3), (100, 100))
    rng = np.random.default_rng(2)
    p0 = rng.uniform(0, 100, (50, 2))
    collapsed = estimate_homography(p0, np.tile([[5.0, 5.0]], (50, 1)), size0=(100, 100))
    assert collapsed.status != FitStatus.OK


def test_estimate_similarity_recovers_transform_with_80_percent_outliers():
    rng = np.random.default_rng(3)
    a, s = np.radians(-74.0), 1.2
    S = np.array([[s * np.cos(a), -s * np.sin(a), 47.0], [s * np.sin(a), s * np.cos(a), 350.0], [0, 0, 1]])
    p0 = rng.uniform(0, 256, (150, 2))
    p1 = warp_points(S, p0) + rng.normal(0, 0.5, (150, 2))
    p1[:120] = rng.uniform(0, 512, (120, 2))  # 80 % outliers: a 4-point homography sample is clean 0.16 % of the time
    fit = estimate_similarity(p0, p1, size0=(256, 256), threshold_px=3.0)
    assert fit.status == FitStatus.OK
    assert fit.inliers[120:].mean() > 0.9 and fit.inliers[:120].mean() < 0.05
    assert pck(fit.H, S, size0=(256, 256), size1=(512, 512))["pck1"] == 100.0
    np.testing.assert_array_equal(estimate_similarity(p0, p1, size0=(256, 256), threshold_px=3.0).H, fit.H)
    few = estimate_similarity(p0[:1], p1[:1], size0=(256, 256))
    assert few.status == FitStatus.TOO_FEW_MATCHES
