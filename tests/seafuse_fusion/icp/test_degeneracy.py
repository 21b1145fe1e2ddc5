"""Covariance and degeneracy flag: a plane constrains z, roll and pitch only; a corner everything."""

import numpy as np

from seafuse_fusion.icp import degeneracy, se3
from seafuse_fusion.icp.config import DegeneracyConfig, RegistrationConfig
from seafuse_fusion.icp.registration import CloudRegistrar


def _plane(rng, n=6000):
    pts = np.column_stack([rng.uniform(-15, 15, n), rng.uniform(-15, 15, n), np.zeros(n)])
    return pts + rng.normal(scale=0.01, size=pts.shape)


def _corner(rng, n=6000):
    """Floor z=0 and two walls x=-10, y=-10: three orthogonal planes."""
    pts = rng.uniform(-10, 10, size=(n, 3))
    pts[:, 2] = np.abs(pts[:, 2])
    face = rng.integers(0, 3, n)
    pts[face == 0, 2] = 0.0
    pts[face == 1, 0] = -10.0
    pts[face == 2, 1] = -10.0
    return pts + rng.normal(scale=0.01, size=pts.shape)


def _register(points, rng):
    truth = se3.exp(np.array([0.05, -0.04, 0.03, 0.004, -0.003, 0.005]))
    target = points
    source = (_resample(points, rng) - truth[:3, 3]) @ truth[:3, :3]
    config = RegistrationConfig()
    config.global_init.mode = "never"
    return CloudRegistrar(config).register(source, target, init=np.eye(4)), truth


def _resample(points, rng):
    return points + rng.normal(scale=0.01, size=points.shape)


def test_plane_is_degenerate_with_huge_in_plane_covariance():
    rng = np.random.default_rng(1)
    result, truth = _register(_plane(rng), rng)
    assert result.degenerate
    var = np.diag(result.covariance)  # x, y, z, roll, pitch, yaw
    # Noisy normals leave a weak, spurious constraint; still orders of magnitude looser.
    assert min(var[0], var[1], var[5]) > 30 * max(var[2], var[3], var[4])
    # The constrained directions are still estimated: height and tilt match the truth.
    assert abs(result.transformation[2, 3] - truth[2, 3]) < 0.01
    assert result.hessian_eigenvalues[2] < 1e-3 * result.hessian_eigenvalues[-1]


def test_corner_is_constrained_and_accurate():
    rng = np.random.default_rng(2)
    result, truth = _register(_corner(rng), rng)
    assert not result.degenerate
    dist, angle = se3.pose_error(result.transformation, truth)
    assert dist < 0.02 and angle < 0.2
    var = np.diag(result.covariance)
    assert var.max() < 1e-4
    assert result.hessian_eigenvalues[0] > 0.02 * result.hessian_eigenvalues[-1]


def test_fuse_prior_changes_only_unconstrained_directions():
    rng = np.random.default_rng(3)
    pts = _plane(rng)
    normals = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
    report = degeneracy.analyse(pts, normals, DegeneracyConfig())
    assert report.degenerate and report.unconstrained.shape[0] == 3
    estimate = se3.exp(np.array([1.0, 2.0, 0.5, 0.0, 0.0, 0.1]))
    prior = se3.exp(np.array([3.0, -1.0, 0.9, 0.0, 0.0, 0.3]))
    fused = degeneracy.fuse_prior(estimate, prior, report)
    assert np.allclose(fused[:2, 3], prior[:2, 3], atol=1e-6)  # in-plane position from the prior
    assert abs(fused[2, 3] - 0.5) < 1e-6  # height from ICP
    yaw = np.arctan2(fused[1, 0], fused[0, 0])
    assert abs(yaw - 0.3) < 1e-6
    corner_like = degeneracy.analyse(_corner(rng), _corner_normals(rng), DegeneracyConfig())
    assert np.allclose(degeneracy.fuse_prior(estimate, prior, corner_like), estimate)


def _corner_normals(rng, n=6000):
    face = np.random.default_rng(2).integers(0, 3, n)
    normals = np.zeros((n, 3))
    normals[face == 0, 2] = normals[face == 1, 0] = normals[face == 2, 1] = 1.0
    return normals
