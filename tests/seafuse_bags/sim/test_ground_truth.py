"""Ground truth agrees with the rendered sensors and the scene mesh."""

from __future__ import annotations

import dataclasses

import numpy as np
import open3d as o3d

from seafuse_bags.sim.geometry import interpolate_poses, invert, transform_points
from seafuse_bags.sim.sensors import pinhole_rays
from tests.seafuse_bags.sim.conftest import small_scene


def _mesh_distance(mesh, points):
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.triangles.astype(np.uint32))
    )
    return scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy()


def _backproject(depth, k, pose):
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    valid = depth > 0
    z = depth[valid]
    cam = np.stack([(u[valid] - k[0, 2]) / k[0, 0] * z, (v[valid] - k[1, 2]) / k[1, 1] * z, z], -1)
    return transform_points(pose, cam)


def test_depth_reprojects_onto_the_mesh():
    for name in ("harbor", "tidal_flat", "underwater"):
        scene = small_scene(name, seed=4)
        f = scene.render(1.0, sensors=("camera",))
        assert (f.depth > 0).mean() > 0.3, name
        world = _backproject(f.depth, f.camera_k, f.camera_pose)
        dist = _mesh_distance(scene.mesh_at(1.0)[0], world)
        assert np.percentile(dist, 99) < 0.02 * max(1.0, float(np.median(f.depth[f.depth > 0]))), name


def test_lidar_points_lie_on_the_mesh():
    scene = small_scene(
        "harbor", seed=4, lidar=dataclasses.replace(small_scene("harbor").config.lidar, range_noise_std=0.0)
    )
    f = scene.render(0.5, sensors=("lidar",))
    xyz = np.stack([f.lidar_points[k] for k in "xyz"], -1).astype(float)
    mesh = scene.mesh_at(0.5)[0]
    # Each point was measured from the pose at its own time t: deskew with the interpolated poses.
    poses = interpolate_poses(f.lidar_pose, f.lidar_pose_end, f.lidar_points["t"] / scene.config.lidar.scan_period_s)
    world = np.einsum("nij,nj->ni", poses[:, :3, :3], xyz) + poses[:, :3, 3]
    dist = _mesh_distance(mesh, world)
    assert len(xyz) > 500 and np.percentile(dist, 99) < 0.05
    # Ignoring the motion (one pose for the whole sweep) leaves visible distortion.
    assert np.percentile(_mesh_distance(mesh, transform_points(f.lidar_pose, xyz)), 90) > 0.05


def test_homography_maps_ground_points_camera_to_ambient():
    for pitch_down in (np.pi / 2, np.radians(60)):  # nadir and oblique camera
        cam = small_scene("tidal_flat", seed=3).config.camera
        cam = dataclasses.replace(cam, mount=dataclasses.replace(cam.mount, rpy=(0.0, pitch_down, 0.0)))
        scene = small_scene("tidal_flat", seed=3, camera=cam)
        f = scene.render(2.0)
        world = _backproject(f.depth, f.camera_k, f.camera_pose)
        h, w = f.depth.shape
        u, v = np.meshgrid(np.arange(w), np.arange(h))
        valid = f.depth > 0
        p0 = np.stack([u[valid], v[valid], np.ones(valid.sum())], -1).astype(float)
        mapped = p0 @ f.homography.T
        mapped = mapped[:, :2] / mapped[:, 2:]
        amb = transform_points(invert(f.ambient_pose), world)
        proj = amb @ f.ambient_k.T
        proj = proj[:, :2] / proj[:, 2:]
        ah, aw = f.lidar_ambient.shape
        inside = (proj[:, 0] >= 0) & (proj[:, 0] < aw) & (proj[:, 1] >= 0) & (proj[:, 1] < ah) & (amb[:, 2] > 0)
        assert inside.sum() > 0.3 * valid.sum()
        err = np.linalg.norm(mapped[inside] - proj[inside], axis=1)
        assert np.percentile(err, 95) < 2.0 and err.max() < 5.0, (pitch_down, np.percentile(err, 95))


def test_boxes_contain_their_objects_radar_and_lidar_returns():
    base = small_scene("harbor").config
    radar = dataclasses.replace(base.radar, range_noise_std=0.0, azimuth_noise_deg=0.0, ghost_prob=0.0)
    lidar = dataclasses.replace(base.lidar, range_noise_std=0.0)
    scene = small_scene("harbor", seed=6, radar=radar, lidar=lidar, sea_state=0.5)
    checked = 0
    for f in scene.frames(seconds=1.0, rate_hz=2.0, sensors=("radar", "lidar")):
        boxes = {b.object_id: b for b in f.boxes}
        for sensor in ("radar", "lidar"):
            pts = getattr(f, f"{sensor}_points")
            oid = getattr(f, f"{sensor}_object_id")
            xyz = np.stack([pts[k] for k in "xyz"], -1).astype(float)
            base_xyz = transform_points(f.extrinsics[sensor], xyz)
            for obj in np.unique(oid[oid >= 0]):
                inside = boxes[obj].contains(base_xyz[oid == obj], margin=0.15)
                assert inside.all(), (sensor, boxes[obj].label, inside.mean())
                checked += 1
    assert checked >= 3


def test_boxes_in_base_link_match_world_objects(harbor_frames):
    scene = small_scene("harbor", seed=5)
    f = harbor_frames[1]
    states = {o.object_id: o for o in scene.object_states(f.t)}
    for b in f.boxes:
        world = transform_points(f.base_pose, b.center[None])[0]
        assert np.allclose(world, states[b.object_id].center, atol=1e-6)
        assert np.allclose(f.base_pose[:3, :3] @ b.velocity, states[b.object_id].velocity, atol=1e-6)
        assert -np.pi < b.yaw <= np.pi


def test_camera_object_ids_project_inside_boxes(harbor_frames):
    f = harbor_frames[0]
    world = _backproject(f.depth, f.camera_k, f.camera_pose)
    oid = f.camera_object_id[f.depth > 0]
    base_xyz = transform_points(invert(f.base_pose), world)
    boxes = {b.object_id: b for b in f.boxes}
    seen = [o for o in np.unique(oid) if o >= 0]
    assert seen
    for o in seen:
        assert boxes[o].contains(base_xyz[oid == o], margin=0.15).mean() > 0.99


def test_pinhole_rays_z_is_depth():
    k = np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]])
    origin, dirs = pinhole_rays(k, 64, 48, np.eye(4))
    assert np.allclose(dirs[:, 2], 1.0) and np.allclose(origin, 0)


def test_velocities_match_the_trajectory():
    from seafuse_bags.sim.geometry import rotation_exp

    for name in ("harbor", "tidal_flat", "underwater"):
        a, b = list(small_scene(name, seed=2).frames(seconds=0.02, rate_hz=100.0, sensors=()))
        dt = 0.01
        assert np.allclose((b.base_pose[:3, 3] - a.base_pose[:3, 3]) / dt, a.base_velocity, atol=0.05), name
        predicted = a.base_pose[:3, :3] @ rotation_exp(a.base_angular_velocity[None] * dt)[0]
        assert np.allclose(predicted, b.base_pose[:3, :3], atol=1e-4), name
