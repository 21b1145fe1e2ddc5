"""panorama.py: the guessed camera's view of a panorama against the simulator's own panorama model, its
rendering, the guess from a sensors.yaml, and what the node publishes for a panorama."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from seafuse_common.config import ConfigError
from seafuse_fusion.matcher.ground_truth import load_rig
from seafuse_fusion.matcher.panorama import PanoramaConfig, PanoramaView, guess_from_sensors
from seafuse_fusion.matcher.pipeline import CrossModalPipeline
from seafuse_fusion.matcher.publish import PANORAMA_STATUS, match_for_publication

HARBOR = Path(__file__).resolve().parents[3] / "bags" / "data" / "harbor" / "sensors.yaml"
CAMERA, PANORAMA = (160, 120), (512, 16)


def _harbor_rig():
    if not HARBOR.is_file():
        pytest.skip("shipped harbor bag missing")
    return load_rig(HARBOR)


def test_view_to_panorama_is_the_simulators_panorama_projection():
    rig = _harbor_rig()
    config = PanoramaConfig(camera_azimuth_deg=25.0, camera_elevation_deg=-4.0, camera_hfov_deg=70.0)
    view = PanoramaView(config, camera_size=CAMERA, panorama_size=(rig.ambient.width, rig.ambient.height))
    pixels = np.random.default_rng(0).uniform([0, 0], CAMERA, (200, 2))
    rays = np.c_[pixels, np.ones(len(pixels))] @ view.k_inv.T @ view.rotation.T  # the view's rays, LiDAR frame
    expected, inside = rig.ambient.project(rays)
    got = view.to_panorama(pixels)
    np.testing.assert_allclose(got, expected, atol=1e-6)
    np.testing.assert_array_equal(view.on_panorama(got), inside)
    # the optical axis lands on the guessed azimuth and elevation
    centre = view.to_panorama([[(CAMERA[0] - 1) / 2, (CAMERA[1] - 1) / 2]])[0]
    np.testing.assert_allclose(centre, [(512 - 1) / 2 - 25.0 / 360 * 512, (22.5 + 4.0) / 45.0 * 15], atol=1e-9)


def test_render_samples_the_panorama_where_the_view_looks():
    columns = np.tile(np.arange(PANORAMA[0], dtype=np.float32), (PANORAMA[1], 1))  # value = column index
    view = PanoramaView(PanoramaConfig(camera_hfov_deg=70.0), camera_size=CAMERA, panorama_size=PANORAMA)
    image = view.render(columns)
    assert image.shape == CAMERA[::-1] and image.dtype == np.float32
    maps = view.to_panorama(np.stack(np.meshgrid(np.arange(CAMERA[0]), np.arange(CAMERA[1])), -1).reshape(-1, 2))
    on = view.on_panorama(maps).reshape(CAMERA[::-1])
    np.testing.assert_allclose(image[on], maps[:, 0].reshape(CAMERA[::-1])[on], atol=1e-3)
    assert np.all(image[~on] == 0)  # below the last ring (the camera looks 30 deg down at its bottom row)
    assert (~on).any() and on.mean() > 0.5
    # integer panoramas keep their dtype; a view across the seam wraps
    behind = PanoramaView(PanoramaConfig(camera_azimuth_deg=180.0), camera_size=CAMERA, panorama_size=PANORAMA)
    wrapped = behind.render(columns.astype(np.uint16))
    assert wrapped.dtype == np.uint16 and wrapped.max() >= 500 and wrapped[wrapped > 0].min() <= 10


def test_guess_from_sensors_reads_the_camera_axis_and_field_of_view(tmp_path):
    _harbor_rig()
    guess = guess_from_sensors(PanoramaConfig(), HARBOR)
    assert guess.camera_azimuth_deg == pytest.approx(0.0, abs=1e-9)
    assert guess.camera_elevation_deg == pytest.approx(-np.degrees(0.04), abs=1e-6)  # mount.rpy pitch 0.04 rad down
    assert guess.camera_hfov_deg == pytest.approx(70.0, abs=1e-6)
    no_lidar = tmp_path / "sensors.yaml"
    no_lidar.write_text(
        "frames:\n  camera:\n    frame_id: camera_optical\n    base_link_to_sensor: " + str(np.eye(4).tolist())
    )
    with pytest.raises(ConfigError, match="lidar"):
        guess_from_sensors(PanoramaConfig(), no_lidar)
    bad_k = tmp_path / "bad_k.yaml"
    bad_k.write_text(HARBOR.read_text().replace("intrinsics:\n      width: 160", "intrinsics:\n      width: -160", 1))
    with pytest.raises(ConfigError, match="intrinsics"):
        guess_from_sensors(PanoramaConfig(), bad_k)


@pytest.mark.parametrize(
    "bad",
    [dict(min_aspect=1.0), dict(camera_hfov_deg=180.0), dict(rows_elevation_deg=(-10.0, 10.0)), dict(grid_step_px=0.5)],
)
def test_config_is_validated(bad):
    with pytest.raises(ConfigError):
        PanoramaConfig(**bad).validate()


def test_a_panorama_is_published_as_the_guessed_projection_without_a_homography():
    rig = _harbor_rig()
    config = guess_from_sensors(PanoramaConfig(), HARBOR)
    camera = np.random.default_rng(1).integers(0, 255, (*CAMERA[::-1], 3), dtype=np.uint8)
    ambient = np.random.default_rng(2).integers(0, 2**16, PANORAMA[::-1], dtype=np.uint16)
    out = match_for_publication(CrossModalPipeline(), camera, ambient, config)
    assert out.status == PANORAMA_STATUS and out.H is None and out.result.source == "nominal"
    assert out.image1.shape == CAMERA[::-1]  # the view, for the overlay
    assert len(out.kpts0) == len(out.kpts1) == len(out.inliers) == len(out.scores) > 0 and out.inliers.all()
    view = PanoramaView(config, camera_size=CAMERA, panorama_size=PANORAMA)
    np.testing.assert_allclose(out.kpts1, view.to_panorama(out.kpts0), atol=1e-4)
    assert np.all(out.kpts1[:, 1] >= -0.5) and np.all(out.kpts1[:, 1] <= rig.ambient.height - 0.5)
    np.testing.assert_allclose(out.kpts0[:, 0] % 4, (CAMERA[0] - 1) / 2 % 4)  # the grid, centred, 4 px apart


def _sea_returns(rig, height_m: float) -> np.ndarray:
    """[M x 3] the LiDAR's beams (rings x columns of its panorama) where they hit a flat sea height_m below it."""
    elevation = np.radians(np.linspace(22.5, -22.5, rig.ambient.height))
    azimuth = np.pi - 2 * np.pi * (np.arange(rig.ambient.width) + 0.5) / rig.ambient.width
    e, a = np.meshgrid(elevation, azimuth, indexing="ij")
    beams = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    down = beams[:, 2] < -0.02
    return beams[down] * (height_m / -beams[down, 2:])


def test_ranged_correspondences_are_exact_on_a_flat_sea_and_skip_the_sky():
    rig = _harbor_rig()
    config = guess_from_sensors(PanoramaConfig(), HARBOR)
    view = PanoramaView(config, camera_size=CAMERA, panorama_size=PANORAMA)
    returns = _sea_returns(rig, 2.6)
    camera_px, panorama_px = view.ranged_correspondences(returns)
    assert len(camera_px) > 300
    # the camera's ray through each published pixel meets the sea at the point the panorama pixel must see
    centre = np.asarray(config.camera_position_m)
    rays = np.c_[camera_px, np.ones(len(camera_px))] @ view.k_inv.T @ view.rotation.T
    sea = centre + rays * ((-2.6 - centre[2]) / rays[:, 2:])
    expected, inside = rig.ambient.project(sea)
    assert inside.all()
    np.testing.assert_allclose(panorama_px, expected, atol=1e-6)
    # at infinite range the same pixels land up to rows away: the parallax the range removes
    assert np.abs(view.to_panorama(camera_px) - expected).max() > 1.0
    horizon_row = np.min(camera_px[:, 1])
    assert horizon_row > CAMERA[1] / 2 - 8  # nothing above the horizon (no returns in the sky)
    behind = returns * np.array([-1.0, 1.0, 1.0])  # the sea behind the LiDAR, so behind the camera
    for few in (returns[:2], returns[:0], behind[behind[:, 0] < 0.5]):  # too few, none, none in front
        assert [len(a) for a in view.ranged_correspondences(few)] == [0, 0]
    sparse = dataclasses.replace(config, range_max_gap_px=2.0)  # the rings lie further apart than 2 px
    assert len(PanoramaView(sparse, camera_size=CAMERA, panorama_size=PANORAMA).ranged_correspondences(returns)[0]) == 0


def test_a_panorama_with_its_scan_is_published_at_the_scans_range():
    rig = _harbor_rig()
    config = guess_from_sensors(PanoramaConfig(), HARBOR)
    camera = np.random.default_rng(1).integers(0, 255, (*CAMERA[::-1], 3), dtype=np.uint8)
    ambient = np.random.default_rng(2).integers(0, 2**16, PANORAMA[::-1], dtype=np.uint16)
    returns = _sea_returns(rig, 2.6)
    out = match_for_publication(CrossModalPipeline(), camera, ambient, config, lidar_points=returns)
    assert out.status == PANORAMA_STATUS and out.H is None and out.result.source == "lidar_range"
    view = PanoramaView(config, camera_size=CAMERA, panorama_size=PANORAMA)
    camera_px, panorama_px = view.ranged_correspondences(returns)
    np.testing.assert_allclose(out.kpts0, camera_px, atol=1e-4)
    np.testing.assert_allclose(out.kpts1, panorama_px, atol=1e-4)
    assert out.inliers.all() and len(out.scores) == len(out.kpts0)
    # the overlay draws them where the rendered view shows those panorama pixels: below the camera pixels, since
    # the LiDAR sits above the camera and looks down on the near sea more steeply
    np.testing.assert_allclose(view.to_panorama(out.kpts1_matched), out.kpts1, atol=1e-3)
    assert np.median(out.kpts1_matched[:, 1] - out.kpts0[:, 1]) > 0.5


def test_from_panorama_inverts_to_panorama():
    config = PanoramaConfig(camera_azimuth_deg=170.0, camera_elevation_deg=-6.0, camera_hfov_deg=70.0)
    view = PanoramaView(config, camera_size=CAMERA, panorama_size=PANORAMA)
    pixels = np.random.default_rng(3).uniform([0, 0], CAMERA, (300, 2))
    np.testing.assert_allclose(view.from_panorama(view.to_panorama(pixels)), pixels, atol=1e-6)  # across the seam
    behind = view.to_panorama(pixels) + np.array([PANORAMA[0] / 2, 0.0])  # the opposite azimuth
    assert np.isnan(view.from_panorama(behind)).all()
