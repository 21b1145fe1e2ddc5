"""LidarOdometry (KISS-ICP) on synthetic sequences: a structured room is tracked from the scans
alone; on a flat plane the scans constrain only height and tilt, the estimate is flagged
degenerate, and the prior supplies the in-plane motion (without it the estimate stays put)."""

import numpy as np
import pytest

from seafuse_fusion.icp import se3
from seafuse_fusion.icp.config import OdometryConfig
from seafuse_fusion.icp.odometry import LidarOdometry
from seafuse_fusion.icp.preprocess import CloudError


def _room(rng, x, n=8000):
    lo, hi = np.array([-25.0, -15.0, -2.0]), np.array([25.0, 15.0, 8.0])
    pts = rng.uniform(lo, hi, size=(n, 3))
    face = rng.integers(0, 6, n)
    for axis in range(3):
        pts[face == 2 * axis, axis] = lo[axis]
        pts[face == 2 * axis + 1, axis] = hi[axis]
    return pts - np.array([x, 0.0, 0.0])


def _plane(rng, x, n=8000):
    pts = np.column_stack([rng.uniform(-40, 40, n), rng.uniform(-40, 40, n), np.full(n, -3.0)])
    pts[:, 2] += rng.normal(scale=0.02, size=n)
    return pts - np.array([x, 0.0, 0.0])


def test_structured_room_is_tracked_without_prior():
    rng = np.random.default_rng(0)
    odo = LidarOdometry(OdometryConfig(deskew=False, voxel_size=0.5))
    for k in range(10):
        res = odo.register_frame(_room(rng, 0.5 * k))
    assert res.pose[0, 3] == pytest.approx(4.5, abs=0.1)
    assert not res.degeneracy.degenerate and not res.fused
    assert len(odo.local_map()) > 1000


@pytest.mark.parametrize("fuse", [True, False])
def test_flat_plane_is_degenerate_and_prior_fills_in(fuse):
    rng = np.random.default_rng(1)
    # Few ICP iterations: on a featureless plane KISS-ICP would otherwise spend hundreds.
    odo = LidarOdometry(OdometryConfig(deskew=False, voxel_size=0.5, fuse_prior=fuse, max_num_iterations=30))
    for k in range(8):
        prior = se3.translation([1.0 * k + 0.05, 0.02, 0.3])  # GNSS-like: right in-plane, wrong height
        res = odo.register_frame(_plane(rng, 1.0 * k), prior=prior)
    assert res.degeneracy.degenerate
    assert res.degeneracy.unconstrained.shape[0] >= 2
    assert abs(res.pose[2, 3]) < 0.1  # height stays the scans' (the prior's 0.3 m is ignored)
    if fuse:
        assert res.fused and res.pose[0, 3] == pytest.approx(7.05, abs=0.1)
    else:
        # Only the patch's far edges constrain x: ICP alone loses metres of the 7 m travelled.
        assert abs(res.pose[0, 3] - 7.05) > 1.0


def test_reset_and_bad_scans():
    rng = np.random.default_rng(2)
    odo = LidarOdometry(OdometryConfig(deskew=True, voxel_size=0.5))
    odo.register_frame(_room(rng, 0.0), np.linspace(0, 0.1, 8000))
    odo.register_frame(_room(rng, 0.3), np.zeros(8000))  # constant t: no deskew, no NaN pose
    assert np.isfinite(odo.pose).all()
    odo.reset()
    assert odo.frames == 0 and np.allclose(odo.pose, np.eye(4))
    with pytest.raises(CloudError):
        odo.register_frame(np.full((100, 3), np.nan))
    with pytest.raises(CloudError):
        odo.register_frame(np.zeros((100, 2)))
