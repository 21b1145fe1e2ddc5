"""The map-anchored odometry core of the ICP node: prior lookup by stamp, the map <- odometry anchor
and its frame changes, the pose covariance from the degeneracy analysis, and the whole on a
synthetic room sequence with priors (anchored at the first prior, a contradicting prior flagged)."""

import numpy as np
import pytest

from seafuse_fusion.icp import degeneracy, se3
from seafuse_fusion.icp.config import DegeneracyConfig, OdometryConfig
from seafuse_fusion.icp.odometry import OdometryResult
from seafuse_fusion.icp.preprocess import CloudError
from seafuse_fusion.icp.tracker import (
    DISAGREEMENT_WINDOW,
    AnchoredOdometry,
    MapAnchor,
    pose_covariance,
)
from tests.seafuse_fusion.icp.test_odometry import _room

S = 1_000_000_000


def _rigid(rng) -> np.ndarray:
    return se3.exp(np.r_[rng.normal(scale=3.0, size=3), rng.normal(scale=0.5, size=3)])


def test_map_anchor_frames_compose():
    rng = np.random.default_rng(0)
    base_to_lidar, prior, pose = _rigid(rng), _rigid(rng), _rigid(rng)
    anchor = MapAnchor(base_to_lidar)
    anchor.anchor(prior)
    np.testing.assert_allclose(anchor.map_from_odom, prior @ base_to_lidar)
    anchor.anchor(_rigid(rng))  # only the first scan anchors
    np.testing.assert_allclose(anchor.map_from_odom, prior @ base_to_lidar)
    # The first prior is the odometry origin; a prior round-trips through the odometry frame.
    np.testing.assert_allclose(anchor.prior_in_odom(prior), np.eye(4), atol=1e-12)
    other = _rigid(rng)
    np.testing.assert_allclose(anchor.map_base(anchor.map_lidar(anchor.prior_in_odom(other))), other, atol=1e-9)
    # REP-105: map -> odom -> base_link is the base_link pose in the map.
    map_base = anchor.map_base(anchor.map_lidar(pose))
    np.testing.assert_allclose(anchor.map_odom() @ anchor.odom_base(pose), map_base, atol=1e-9)
    np.testing.assert_allclose(anchor.odom_base(np.eye(4)), np.eye(4), atol=1e-12)
    pts = rng.normal(size=(5, 3))
    np.testing.assert_allclose(anchor.to_map(pts), pts @ anchor.map_from_odom[:3, :3].T + anchor.map_from_odom[:3, 3])
    unanchored = MapAnchor(base_to_lidar)
    unanchored.anchor(None)
    np.testing.assert_allclose(unanchored.map_from_odom, base_to_lidar)


def _result(points: np.ndarray, normals: np.ndarray, threshold: float) -> OdometryResult:
    report = degeneracy.analyse(points, normals, DegeneracyConfig())
    eye = np.eye(4)
    return OdometryResult(eye, eye, points, points, report, fused=False, threshold=threshold, runtime_s=0.0)


def test_pose_covariance_follows_the_constraints():
    rng = np.random.default_rng(1)
    n = 3000
    # A box: six faces constrain every direction.
    face = rng.integers(0, 6, n)
    axis, sign = face // 2, np.where(face % 2, 1.0, -1.0)
    box = rng.uniform(-10, 10, size=(n, 3))
    box[np.arange(n), axis] = 10.0 * sign
    normals = np.zeros((n, 3))
    normals[np.arange(n), axis] = -sign
    cov = pose_covariance(_result(box, normals, 0.2))
    assert cov.shape == (6, 6)
    np.testing.assert_allclose(cov, cov.T, atol=1e-15)
    assert np.linalg.eigvalsh(cov).min() > 0
    assert np.diag(cov)[:3].max() < 1e-4 and np.diag(cov)[3:].max() < 1e-5
    # Variance scales with sigma^2: twice the correspondence threshold, four times the variance.
    np.testing.assert_allclose(pose_covariance(_result(box, normals, 0.4)), 4 * cov, rtol=1e-9)
    # A plane constrains z, roll and pitch only: x, y and yaw get the huge (clipped) variance.
    plane = np.column_stack([rng.uniform(-30, 30, n), rng.uniform(-30, 30, n), np.zeros(n)])
    flat = np.diag(pose_covariance(_result(plane, np.tile([0.0, 0.0, 1.0], (n, 1)), 0.2)))
    assert flat[0] > 1e3 and flat[1] > 1e3 and flat[5] > 1e3, flat
    assert flat[2] < 1e-4 and flat[3] < 1e-4 and flat[4] < 1e-4, flat


def _tracker(base_to_lidar=None) -> AnchoredOdometry:
    cfg = OdometryConfig(deskew=False, voxel_size=0.5)
    return AnchoredOdometry(cfg, DegeneracyConfig(), np.eye(4) if base_to_lidar is None else base_to_lidar)


def test_anchored_odometry_in_the_map_frame():
    rng = np.random.default_rng(2)
    start = se3.exp(np.r_[100.0, -50.0, 2.0, 0.0, 0.0, 0.3])  # map <- base_link at the first scan
    tracker = _tracker()
    assert not tracker.has_map
    for k in range(6):
        tracker.add_prior(k * S, start @ se3.translation([0.5 * k, 0.0, 0.0]))
        tracked = tracker.register(k * S, _room(rng, 0.5 * k), None)
    assert tracker.has_map
    np.testing.assert_allclose(tracker.anchor.map_from_odom, start)
    truth = start @ se3.translation([2.5, 0.0, 0.0])
    assert np.linalg.norm(tracked.map_base[:3, 3] - truth[:3, 3]) < 0.1
    np.testing.assert_allclose(tracked.map_odom @ tracked.odom_base, tracked.map_base, atol=1e-9)
    np.testing.assert_allclose(tracked.covariance, pose_covariance(tracked.scan))
    assert tracked.prior_check is not None and tracked.prior_check.median_m < 0.2
    assert not tracked.prior_check.contradicts
    # The map cloud is in the map frame: near the start pose, not the odometry origin.
    cloud = tracker.map_cloud(500)
    assert len(cloud) == 500 and np.linalg.norm(cloud.mean(axis=0)[:2] - start[:2, 3]) < 15.0
    # A scan with no prior within prior_max_age_s: no prior check.
    assert tracker.register(int(6.5 * S), _room(rng, 3.0), None).prior_check is None
    with pytest.raises(CloudError):
        tracker.register(7 * S, np.zeros((10, 3)), None)
    tracker.reset()
    assert not tracker.has_map and len(tracker.priors) == 0 and tracker.anchor.map_from_odom is None


def test_a_contradicting_prior_is_flagged_after_a_window():
    rng = np.random.default_rng(3)
    tracker = _tracker()
    checks = []
    for k in range(DISAGREEMENT_WINDOW):
        # Right for the first scan (the anchor), then 8 m off sideways: a prior in another frame.
        offset = 0.0 if k == 0 else 8.0
        tracker.add_prior(k * S, se3.translation([0.3 * k, offset, 0.0]))
        checks.append(tracker.register(k * S, _room(rng, 0.3 * k), None).prior_check)
    assert not any(c.contradicts for c in checks[:-1])  # the window is not full yet
    assert checks[-1].contradicts and checks[-1].median_m == pytest.approx(8.0, abs=0.5)


def test_coasting_on_the_prior_through_a_gap_in_the_scans():
    rng = np.random.default_rng(4)
    tracker = _tracker()
    assert tracker.coast(0) is None  # no map yet

    def truth(k: int) -> np.ndarray:
        return se3.translation([0.4 * k, 0.0, 0.0])

    for k in range(4):
        tracker.add_prior(k * S, truth(k))
        last = tracker.register(k * S, _room(rng, 0.4 * k), None)
    assert not tracker.coasting
    assert tracker.coast(10 * S) is None  # no prior near that stamp
    coasted = {}
    for k in range(4, 20):  # 16 s without scans; the platform moves 6.4 m meanwhile
        tracker.add_prior(k * S, truth(k))
        coasted[k] = tracker.coast(k * S)
    assert tracker.coasting
    for k, pose in coasted.items():
        # The prior's motion since the last scan, on the last scan's pose.
        expected = last.map_base @ np.linalg.inv(truth(3)) @ truth(k)
        np.testing.assert_allclose(pose.map_base, expected, atol=1e-9)
        np.testing.assert_allclose(pose.map_odom @ pose.odom_base, pose.map_base, atol=1e-9)
        assert pose.since_scan_s == pytest.approx(k - 3)
    cfg = tracker.config
    growth = np.diag(coasted[19].covariance - last.covariance)
    np.testing.assert_allclose(growth, 16 * np.r_[[cfg.coast_position_rate] * 3, [cfg.coast_rotation_rate] * 3])
    # The first scan back starts from the coasted pose (8 m from the last one) and is on track.
    tracker.add_prior(20 * S, truth(20))
    back = tracker.register(20 * S, _room(rng, 8.0), None)
    assert not tracker.coasting
    assert np.linalg.norm(back.map_base[:3, 3] - truth(20)[:3, 3]) < 0.1
    assert back.covariance[0, 0] < 0.1 * coasted[19].covariance[0, 0]
