"""Sensor outputs: shapes, dtypes, fields, presets and the physical effects each model promises."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from seafuse_bags.sim import make_scene
from seafuse_bags.sim.materials import material_id
from seafuse_bags.sim.overrides import apply_overrides
from seafuse_bags.sim.presets import preset_config
from seafuse_bags.sim.raycast import Raycaster
from seafuse_bags.sim.sensors import Lighting, lidar_preset, render_lidar
from seafuse_common.config import ConfigError
from tests.seafuse_bags.sim.conftest import small_scene


def test_harbor_frame_shapes(harbor_frames):
    f = harbor_frames[0]
    assert f.rgb.shape == (72, 96, 3) and f.rgb.dtype == np.uint8
    assert f.depth.shape == (72, 96) and f.depth.dtype == np.float32
    assert f.camera_k.shape == (3, 3) and f.camera_pose.shape == (4, 4)
    assert f.lidar_points.dtype.names == ("x", "y", "z", "intensity", "ring", "t")
    assert f.lidar_points.dtype["ring"] == np.uint16 and f.lidar_points.dtype["x"] == np.float32
    assert f.lidar_ambient.shape == (16, 512) and f.lidar_ambient.dtype == np.uint16
    assert f.radar_points.dtype.names == ("x", "y", "z", "doppler", "rcs")
    assert 0 < len(f.radar_points) <= 128
    assert {b.label for b in f.boxes} == {"boat", "buoy", "debris"}
    assert f.homography is None and f.ambient_k is None
    assert harbor_frames[1].stamp_ns - f.stamp_ns == 500_000_000


@pytest.mark.parametrize("preset,rings", [("os32", 32), ("os128", 128)])
def test_lidar_presets(preset, rings):
    cfg = preset_config("harbor")
    scene = make_scene("harbor", seed=0, config=dataclasses.replace(cfg, lidar=lidar_preset(preset)))
    f = scene.render(0.0, sensors=("lidar",))
    pts = f.lidar_points
    assert f.lidar_ambient.shape == (rings, 1024)
    assert pts["ring"].max() < rings and len(np.unique(pts["ring"])) > rings // 2
    assert pts["t"].min() >= 0.0 and pts["t"].max() < scene.config.lidar.scan_period_s
    r = np.sqrt(pts["x"] ** 2 + pts["y"] ** 2 + pts["z"] ** 2)
    assert r.min() >= scene.config.lidar.min_range and r.max() <= scene.config.lidar.max_range
    assert np.isfinite(pts["intensity"]).all()


def test_lidar_drops_water_returns():
    scene = small_scene("harbor", seed=1, sea_state=0.0)
    caster = Raycaster(scene.mesh_at(0.0)[0])
    cfg = dataclasses.replace(lidar_preset("os32"), vfov_deg=(-30.0, -5.0))  # mostly water below the horizon
    pose = scene.platform(0.0)[0] @ cfg.mount.extrinsic(optical=False)
    scan = render_lidar(caster, cfg, pose, Lighting(), np.random.default_rng(0))
    expected = cfg.rings * cfg.columns
    assert len(scan.points) < 0.5 * expected  # specular water loses most returns


def test_radar_fov_ghosts_and_clutter(harbor_frames):
    cfg = small_scene("harbor").config.radar
    pts = np.concatenate([f.radar_points for f in harbor_frames])
    oid = np.concatenate([f.radar_object_id for f in harbor_frames])
    az = np.degrees(np.arctan2(pts["y"], pts["x"]))
    assert np.abs(az).max() <= cfg.azimuth_fov_deg / 2
    assert (oid == -2).any() and (oid == -3).any() and (oid >= 0).any()
    ghosts = pts[oid == -2]
    assert (ghosts["z"] < 0).all()  # mirrored below the water (sensor at 1.2 m over the surface)


def test_radar_doppler_of_moving_objects(harbor_frames):
    checked = 0
    for f in harbor_frames:
        rot = f.radar_pose[:3, :3]
        for box in f.boxes:
            sel = f.radar_object_id == box.object_id
            if not sel.any():
                continue
            p = np.stack([f.radar_points[k] for k in "xyz"], -1)[sel].astype(float)
            u = p / np.linalg.norm(p, axis=1, keepdims=True)
            v_rel_r = rot.T @ (f.base_pose[:3, :3] @ box.velocity - f.base_velocity)
            assert np.allclose(f.radar_points["doppler"][sel], u @ v_rel_r, atol=0.6), box.label
            checked += 1
    assert checked >= 2


def test_camera_exposure_changes_brightness():
    scene = small_scene("harbor", seed=0)
    cam = scene.config.camera
    t_hi, t_lo = cam.exposure_period_s / 4, 3 * cam.exposure_period_s / 4
    hi = scene.render(t_hi, sensors=("camera",)).rgb.astype(float).mean()
    lo = scene.render(t_lo, sensors=("camera",)).rgb.astype(float).mean()
    assert hi > lo + 10


def test_tidal_flat_ambient_differs_from_camera():
    scene = small_scene("tidal_flat", seed=1)
    f = scene.render(0.0)
    assert f.lidar_ambient.shape == (96, 128) and f.ambient_k is not None
    # Classify ambient pixels by the material they see: vegetation bright, water dark in NIR.
    from seafuse_bags.sim.sensors import pinhole_rays

    origin, dirs = pinhole_rays(f.ambient_k, 128, 96, f.ambient_pose)
    mat = Raycaster(scene.terrain).cast(origin[None], dirs).material.reshape(96, 128)
    veg, water = mat == material_id("vegetation"), np.isin(mat, [material_id("water"), material_id("standing_water")])
    assert veg.sum() > 50 and water.sum() > 50
    amb = f.lidar_ambient.astype(float)
    assert amb[veg].mean() > 3 * amb[water].mean()
    # In the visible image vegetation is dark: not brighter than twice the water.
    origin, dirs = pinhole_rays(f.camera_k, 96, 72, f.camera_pose)
    cmat = Raycaster(scene.terrain).cast(origin[None], dirs).material.reshape(72, 96)
    gray = f.rgb.astype(float).mean(axis=2)
    cveg, cwater = cmat == material_id("vegetation"), cmat == material_id("water")
    assert gray[cveg].mean() < 2 * gray[cwater].mean()


def test_underwater_red_fades_with_distance():
    scene = small_scene("underwater", seed=0)
    f = scene.render(0.0, sensors=("camera",))
    near, far = (f.depth > 0) & (f.depth < 3.0), f.depth > 8.0
    assert near.sum() > 20 and far.sum() > 20
    ratio = f.rgb[..., 0].astype(float) / (f.rgb[..., 2].astype(float) + 1)
    assert ratio[near].mean() > ratio[far].mean() + 0.05


def test_nav_pose_is_noisy_but_close(harbor_frames):
    for f in harbor_frames:
        err = np.linalg.norm(f.nav_pose[:3, 3] - f.base_pose[:3, 3])
        assert 0.0 < err < 3.0


def test_config_validation_and_overrides():
    cfg = apply_overrides(preset_config("harbor"), ["boats=7", "camera.width=64", "radar.max_points=10"])
    assert cfg.boats == 7 and cfg.camera.width == 64 and cfg.radar.max_points == 10
    with pytest.raises(ConfigError):
        apply_overrides(preset_config("harbor"), ["camera.width=0"])
    with pytest.raises(ConfigError):
        apply_overrides(preset_config("harbor"), ["nonsense=1"])
    with pytest.raises(ConfigError):
        make_scene("tidal_flat", altitude=-5.0)
