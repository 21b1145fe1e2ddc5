"""Geometry helpers: pose interpolation, plane fit, noise range, mesh builders."""

from __future__ import annotations

import numpy as np

from seafuse_bags.sim.geometry import box_mesh, fit_plane, interpolate_poses, pose_rpy, rotation_exp, rotation_log
from seafuse_bags.sim.noise import value_noise


def test_interpolate_poses_hits_both_ends_and_midpoint():
    t0 = pose_rpy(1.0, 2.0, 3.0, 0.1, -0.2, 0.3)
    t1 = pose_rpy(2.0, 0.0, 3.5, 0.15, -0.1, 0.6)
    poses = interpolate_poses(t0, t1, np.array([0.0, 0.5, 1.0]))
    assert np.allclose(poses[0], t0) and np.allclose(poses[2], t1)
    assert np.allclose(poses[1][:3, 3], (t0[:3, 3] + t1[:3, 3]) / 2)
    assert np.allclose(poses[1][:3, :3] @ poses[1][:3, :3].T, np.eye(3))


def test_rotation_log_exp_roundtrip():
    rot = pose_rpy(0, 0, 0, 0.4, -0.7, 2.0)[:3, :3]
    assert np.allclose(rotation_exp(rotation_log(rot)[None])[0], rot)


def test_fit_plane_recovers_tilted_plane():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-10, 10, (500, 2))
    pts = np.column_stack([xy, 0.1 * xy[:, 0] + 2.0])
    n, d = fit_plane(pts)
    assert np.allclose(pts @ n, d, atol=1e-9) and n[2] > 0


def test_value_noise_range_and_determinism():
    x, y = np.meshgrid(np.linspace(-50, 50, 64), np.linspace(-50, 50, 64))
    a = value_noise(x, y, scale=5.0, seed=3)
    assert np.array_equal(a, value_noise(x, y, scale=5.0, seed=3))
    assert -1.0 <= a.min() < -0.3 and 0.3 < a.max() <= 1.0
    assert not np.array_equal(a, value_noise(x, y, scale=5.0, seed=4))


def test_box_mesh_is_closed_and_outward():
    m = box_mesh((2.0, 4.0, 6.0), 0)
    v = m.vertices[m.triangles]
    normals = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    centres = v.mean(axis=1)
    assert (np.sum(normals * centres, axis=1) > 0).all()
    assert np.isclose(np.abs(normals).sum() / 2, 2 * (2 * 4 + 2 * 6 + 4 * 6))
