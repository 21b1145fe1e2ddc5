"""Cloud registration on the real small_gicp pair (the project's own tolerances) and on synthetic
clouds: fitness / RMSE / curve semantics, centroid and global initialisation."""

import numpy as np
import pytest

from seafuse_fusion.icp import se3
from seafuse_fusion.icp.config import RegistrationConfig
from seafuse_fusion.icp.preprocess import CloudError
from seafuse_fusion.icp.registration import CloudRegistrar, read_cloud
from tests.helpers import data_path, real_data

PAIR = data_path("small_gicp")


@pytest.fixture(scope="module")
def real_pair():
    real_data("small_gicp/source.ply")
    registrar = CloudRegistrar()
    source, target = read_cloud(PAIR / "source.ply"), read_cloud(PAIR / "target.ply")
    return registrar, source, registrar.prepare(target), np.loadtxt(PAIR / "T_target_source.txt")


def test_real_pair_from_identity_within_small_gicp_tolerance(real_pair):
    registrar, source, target, reference = real_pair
    result = registrar.register(source, target, init=np.eye(4))
    dist, angle = se3.pose_error(result.transformation, reference)
    assert dist < 0.05 and np.radians(angle) < 0.05, (dist, angle)
    assert result.converged and not result.degenerate
    assert result.fitness > 0.9 and 0.0 < result.inlier_rmse < result.max_correspondence_distance
    # The curve starts at the initial pose and ends at the reported RMSE.
    assert len(result.rmse_curve) == result.iterations + 1
    assert result.rmse_curve[-1] == pytest.approx(result.inlier_rmse)
    assert result.rmse_curve[-1] < result.rmse_curve[0]
    cov = result.covariance
    assert np.allclose(cov, cov.T) and np.all(np.linalg.eigvalsh(cov) > 0)
    assert list(result.hessian_eigenvalues) == sorted(result.hessian_eigenvalues)


def test_real_pair_from_perturbations(real_pair):
    registrar, source, target, reference = real_pair
    rng = np.random.default_rng(7)
    for _ in range(6):
        init = reference @ se3.random_perturbation(rng, angle_deg=(5, 10), dist_m=(0.3, 0.5))
        result = registrar.register(source, target, init=init)
        dist, angle = se3.pose_error(result.transformation, reference)
        assert dist < 0.2 and angle < 2.5, (dist, angle, result.initialisation)


def test_real_pair_large_offset_needs_and_gets_global_init(real_pair):
    registrar, source, target, reference = real_pair
    init = reference @ se3.exp(np.array([3.0, -2.0, 0.0, 0.0, 0.0, np.radians(50)]))
    result = registrar.register(source, target, init=init)
    dist, angle = se3.pose_error(result.transformation, reference)
    assert result.initialisation == "global"
    assert dist < 0.2 and angle < 2.5, (dist, angle)
    never = CloudRegistrar(RegistrationConfig())
    never.config.global_init.mode = "never"
    local = never.register(source, target, init=init)
    assert se3.pose_error(local.transformation, reference)[1] > 2.5, "local ICP alone should fail from 50 deg"


def _box_surface(rng, n=4000, size=(4.0, 3.0, 2.0)):
    """Points on the surface of an axis-aligned box (a structured object)."""
    size = np.asarray(size)
    pts = rng.uniform(-0.5, 0.5, size=(n, 3)) * size
    face = rng.integers(0, 3, n)
    pts[np.arange(n), face] = np.sign(rng.uniform(-1, 1, n)) * size[face] / 2
    return pts


def test_synthetic_object_without_prior_uses_centroid_or_global():
    rng = np.random.default_rng(0)
    target = _box_surface(rng) + np.array([10.0, 5.0, 1.0])
    truth = se3.exp(np.array([1.5, -0.5, 0.2, 0.0, 0.0, np.radians(25)]))
    source = (target - truth[:3, 3]) @ truth[:3, :3]  # p_target = truth @ p_source
    source += rng.normal(scale=0.01, size=source.shape)
    config = RegistrationConfig()
    config.preprocess.voxel_size, config.preprocess.normal_radius = 0.1, 0.3
    config.refine.max_correspondence_distance, config.refine.kernel_scale = 0.3, 0.1
    config.global_init.voxel_size, config.global_init.feature_radius = 0.2, 1.0
    config.global_init.max_correspondence_distance = 0.3
    result = CloudRegistrar(config).register(source, target)
    dist, angle = se3.pose_error(result.transformation, truth)
    assert dist < 0.05 and angle < 1.0, (dist, angle, result.initialisation)
    assert result.fitness > 0.95


def test_without_prior_global_first_centroid_only_as_fallback():
    rng = np.random.default_rng(1)
    target = _box_surface(rng)
    source = target + np.array([0.2, -0.1, 0.05])
    config = RegistrationConfig()
    config.preprocess.voxel_size, config.preprocess.normal_radius = 0.1, 0.3
    config.global_init.voxel_size, config.global_init.feature_radius = 0.2, 1.0
    config.global_init.mode = "never"
    assert CloudRegistrar(config).register(source, target).initialisation == "centroid"
    config.global_init.mode = "always"
    assert CloudRegistrar(config).register(source, target).initialisation == "global"


def test_bad_clouds_are_rejected():
    registrar = CloudRegistrar()
    with pytest.raises(CloudError):
        registrar.prepare(np.zeros((0, 3)))
    with pytest.raises(CloudError):
        registrar.prepare(np.full((100, 3), np.nan))
    with pytest.raises(CloudError):
        registrar.prepare(np.zeros((10, 2)))
