"""Radar-only DBSCAN baseline and the calibration-dependent late fusion."""

import numpy as np

from seafuse_fusion.detector.augment import paper_noise_std, rotation_noise
from seafuse_fusion.detector.baselines import ProjectionLateFusion, RadarClusterBaseline, dbscan
from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.evaluate import perturbed_extrinsics, perturbed_frames, rotate_camera
from seafuse_fusion.detector.geometry import iou_matrix
from tests.seafuse_fusion.detector.synthetic import synthetic_frames


def test_dbscan_two_clusters_and_noise():
    xy = np.array([[0, 0], [0.5, 0], [0, 0.5], [10, 10], [10.4, 10], [50, 50]], float)
    labels = dbscan(xy, eps=1.0, min_samples=2)
    assert labels[0] == labels[1] == labels[2] != labels[3] == labels[4]
    assert labels[5] == -1


def test_radar_baseline_finds_the_boat():
    frame = synthetic_frames(1, DetectorConfig(), seed=2)[0]
    pred = RadarClusterBaseline().detect(frame["radar"], frame["ext_radar"])
    boat = frame["boxes"][:1, [0, 1, 3, 4, 6]]
    assert len(pred) >= 1
    assert iou_matrix(pred.bev, boat).max() > 0.2


def test_late_fusion_needs_image_support():
    frame = synthetic_frames(1, DetectorConfig(), seed=2)[0]
    late = ProjectionLateFusion(RadarClusterBaseline())
    blank = np.full_like(frame["image"], 120)
    assert len(late.detect(frame["radar"], blank, frame["camera_k"], frame["ext_camera"], frame["ext_radar"])) == 0


def test_rotation_noise_warps_the_image():
    cfg = DetectorConfig()
    frame = synthetic_frames(1, cfg)[0]
    same = rotate_camera(frame["image"], frame["camera_k"], np.eye(3))
    np.testing.assert_array_equal(same, frame["image"])
    noisy = perturbed_frames([frame], 5.0, seed=0)[0]
    assert not np.array_equal(noisy["image"], frame["image"])
    np.testing.assert_array_equal(noisy["radar"], frame["radar"])


def test_paper_noise_level_is_a_three_sigma_bound():
    """Paper 003 Sec. 4.3.3: theta = x * level, x ~ N(0, 1/3^2): per-axis std level / 3."""
    rng = np.random.default_rng(0)
    std = paper_noise_std(6.0)
    angles = []
    for _ in range(2000):
        rot = rotation_noise(std, rng)
        angles.append(np.degrees(np.arcsin(np.clip(-rot[2, 0], -1, 1))))  # pitch of R = Rz Ry Rx
    assert std == 2.0
    assert abs(np.std(angles) - 2.0) < 0.1
    assert np.mean(np.abs(angles) <= 6.0) > 0.99


def test_extrinsic_noise_moves_the_calibration_only():
    frame = synthetic_frames(1, DetectorConfig(), seed=2)[0]
    noisy = perturbed_extrinsics([frame], 2.0, seed=0)[0]
    np.testing.assert_array_equal(noisy["image"], frame["image"])
    np.testing.assert_array_equal(noisy["radar"], frame["radar"])
    np.testing.assert_array_equal(noisy["ext_camera"][:3, 3], frame["ext_camera"][:3, 3])
    rot = noisy["ext_camera"][:3, :3]
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-9)
    assert not np.allclose(rot, frame["ext_camera"][:3, :3])
    assert perturbed_extrinsics([frame], 0.0, seed=0)[0] is frame
    # the projection late fusion depends on that calibration: its boat is gone under the noisy one
    late = ProjectionLateFusion(RadarClusterBaseline())
    args = ("radar", "image", "camera_k", "ext_camera", "ext_radar")
    assert len(late.detect(*(frame[k] for k in args))) == 1
    assert len(late.detect(*(noisy[k] for k in args))) == 0
