"""LiDAR free space: swept rays without a return (free_ray_range) and the export's carving test (in_free_space)."""

from pathlib import Path

import numpy as np
import pytest

from seafuse_common.config import ConfigError
from seafuse_common.sensors import LidarBeams, lidar_beams
from seafuse_recon.geometry import free_ray_range, in_free_space
from seafuse_recon.ros.bag_data import load_bag

REPO = Path(__file__).resolve().parents[2]

BEAMS = LidarBeams((-22.5, 22.5), 16, 120.0)
K = np.array([100.0, 100.0, 79.5, 59.5])  # 160 x 120, about 77 deg across
# Camera at 2 m looking along world +x, level: optical z = world x, optical y = world -z.
C2W = np.eye(4)
C2W[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
C2W[:3, 3] = [0.0, 0.0, 2.0]


def _ground_returns() -> np.ndarray:
    """LiDAR returns (camera frame) on flat ground 2 m below the camera, 3-60 m ahead: nothing above the horizon."""
    x, y = np.meshgrid(np.linspace(3, 60, 200), np.linspace(-40, 40, 200))
    world = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1)
    return (world - C2W[:3, 3]) @ C2W[:3, :3]


def test_lidar_beams_come_from_the_sensor_description(tmp_path):
    beams = lidar_beams(REPO / "bags/data/harbor/sensors.yaml")
    assert beams == BEAMS
    assert beams.gap_deg == pytest.approx(4.5)
    assert lidar_beams(REPO / "bags/data/underwater/sensors.yaml") is None  # no LiDAR on the ROV
    bad = tmp_path / "sensors.yaml"
    bad.write_text("frames:\n  lidar:\n    config: {vfov_deg: [10, -10], rings: 16, max_range: 100}\n")
    with pytest.raises(ConfigError, match="low < high"):
        lidar_beams(bad)
    bad.write_text("frames:\n  camera: {}\n")
    assert lidar_beams(bad) is None


def test_free_rays_are_the_swept_sky_above_the_horizon():
    free = free_ray_range(_ground_returns(), K, 160, 120, beams=BEAMS, lidar_from_cam=C2W[:3, :3], up_cam=C2W[2, :3])
    v, u = np.mgrid[0:120, 0:160] + 0.5
    elevation = np.degrees(np.arctan2(59.5 - v, np.hypot(100.0, u - 79.5)))  # per pixel: the camera is level
    assert set(np.unique(free)) == {0.0, 120.0}
    assert np.all(free[(elevation > 4.5) & (elevation < 22.0)] == 120.0)  # swept sky past the ground's gap
    assert np.all(free[elevation > 22.5] == 0.0)  # above the top beam: never swept
    assert np.all(free[elevation < 0.5] == 0.0)  # below the horizon: water may just have dropped the return


def test_a_return_in_the_sky_keeps_its_rays_from_being_free():
    mast = np.array([[0.0, -2.0, 20.0]])  # 20 m ahead, 2 m above the camera: about 5.7 deg up, centre column
    free = free_ray_range(np.concatenate([_ground_returns(), mast]), K, 160, 120, beams=BEAMS,
                          lidar_from_cam=C2W[:3, :3], up_cam=C2W[2, :3])  # fmt: skip
    row = int(59.5 - 100.0 * 2.0 / 20.0)
    assert free[row, 79] == 0.0 and free[row, 79 + 5] == 0.0  # within 4.5 deg of the return
    assert free[row, 79 + 30] == 120.0


def test_in_free_space_carves_points_nearer_than_the_empty_range_only():
    free = free_ray_range(_ground_returns(), K, 160, 120, beams=BEAMS, lidar_from_cam=C2W[:3, :3], up_cam=C2W[2, :3])
    points = np.array([
        [10.0, 0.0, 3.0],    # 1 m above the camera, 10 m ahead: a sky ceiling
        [200.0, 0.0, 30.0],  # up in the sky beyond the LiDAR's 120 m
        [10.0, 0.0, 0.0],    # on the ground
        [-10.0, 0.0, 3.0],   # behind the camera
    ])  # fmt: skip
    assert in_free_space(points, [(K, C2W, free)]).tolist() == [True, False, False, False]
    assert in_free_space(points, []).tolist() == [False] * 4


def test_harbor_frames_carry_free_rays_and_the_nadir_tidal_flat_none():
    train, _ = load_bag(REPO / "bags/data/harbor", ambient=False)
    fractions = [float((f.free_range > 0).mean()) for f in train]
    # 38 % of a harbor frame (its swept sky) today; the camera sees above the LiDAR's top beam too.
    assert 0.32 <= np.mean(fractions) <= 0.45
    train, _ = load_bag(REPO / "bags/data/tidal_flat", ambient=False)
    assert all(f.free_range is None or not (f.free_range > 0).any() for f in train)
