"""Ground truth of the matcher's correspondences (matcher/ground_truth.py): synthetic round trips through a pinhole
and the simulator's panorama, unscorable points, and on the shipped bags: tidal_flat's depth-based positions
against its /gt/homography, harbor's against the LiDAR's own returns (ring and firing column), and the sweep
motion from /gt/odom's twist against the simulator's end-of-sweep pose."""

from pathlib import Path

import numpy as np
import pytest

from seafuse_bags.decoded import cloud_fields, image_array, stamp_ns
from seafuse_bags.sim.geometry import interpolate_poses, invert, plane_homography, pose_rpy, transform_points
from seafuse_bags.sim.sensors import LidarConfig, lidar_directions
from seafuse_fusion.matcher.bag_eval import read_messages
from seafuse_fusion.matcher.correspondence_metrics import correspondence_errors, score_pair, summarize
from seafuse_fusion.matcher.geometry import warp_points
from seafuse_fusion.matcher.ground_truth import (
    GroundTruth,
    Rig,
    camera_points,
    ground_truth_positions,
    load_rig,
    panorama_model,
    pinhole_model,
    sweep_motion,
)

BAGS = Path(__file__).resolve().parents[3] / "bags" / "data"
K = np.array([[110.0, 0.0, 79.5], [0.0, 110.0, 59.5], [0.0, 0.0, 1.0]])


def _pixels(width: int = 160, height: int = 120, step: float = 1.0) -> np.ndarray:
    u, v = np.meshgrid(np.arange(0.0, width - 1, step), np.arange(0.0, height - 1, step))
    return np.stack([u.ravel(), v.ravel()], axis=1)


def _plane_depth(n: np.ndarray, d: float, width: int = 160, height: int = 120) -> np.ndarray:
    """z-depth of the camera (K, at the origin) looking at the plane n . X = d."""
    u, v = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    return (d / (rays @ n)).astype(np.float32)


def test_pinhole_round_trip_matches_the_plane_homography():
    n, d = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0]), 40.0
    base_to_ambient = pose_rpy(0.8, -0.3, 0.2, 0.04, -0.03, 0.05)  # camera = base_link = world
    k1 = np.array([[95.0, 0.0, 63.5], [0.0, 95.0, 47.5], [0.0, 0.0, 1.0]])
    rig = Rig(K, np.eye(4), base_to_ambient, pinhole_model(k=k1, width=128, height=96))
    pts = _pixels(step=3.3)
    gt = ground_truth_positions(points=pts, depth=_plane_depth(n, d), rig=rig)
    H = plane_homography(K, k1, np.eye(4), base_to_ambient, n, d)
    err = np.linalg.norm(gt.uv - warp_points(H, pts), axis=1)[gt.scorable]
    assert gt.scorable.mean() > 0.5 and gt.has_depth.all()
    assert err.max() < 1e-6  # inverse depth is interpolated: exact on a plane
    on_image = (gt.uv[:, 0] >= -0.5) & (gt.uv[:, 0] <= 127.5) & (gt.uv[:, 1] >= -0.5) & (gt.uv[:, 1] <= 95.5)
    np.testing.assert_array_equal(gt.inside, on_image)


def test_panorama_inverts_the_simulator_beams():
    lidar = LidarConfig(rings=16, columns=512, vfov_deg=(-22.5, 22.5))
    model = panorama_model(lidar=lidar)
    dirs, _ = lidar_directions(lidar)
    ranges = np.random.default_rng(0).uniform(1.0, 100.0, dirs.shape[:2])
    uv, inside = model.project((dirs * ranges[..., None]).reshape(-1, 3))
    rows, cols = np.meshgrid(np.arange(16), np.arange(512), indexing="ij")
    assert inside.all()
    np.testing.assert_allclose(uv, np.stack([cols.ravel(), rows.ravel()], axis=1), atol=1e-6)
    _, above = model.project(np.array([[10.0, 0.0, 10.0 * np.tan(np.radians(26.0))]]))  # beyond the top beam
    assert not above.any()


def test_unscorable_points_are_counted_apart():
    depth = np.full((120, 160), 30.0, np.float32)
    depth[:, :40] = 0.0  # sky
    depth[:, 100:] = 60.0  # a depth edge at column 100
    rig = Rig(K, np.eye(4), np.eye(4), pinhole_model(k=K, width=160, height=120))
    pts = np.array([[10.0, 50.0], [70.0, 50.0], [99.5, 50.0], [130.0, 50.0], [-3.0, 50.0]])
    gt = ground_truth_positions(points=pts, depth=depth, rig=rig)
    np.testing.assert_array_equal(gt.has_depth, [False, True, False, True, False])
    np.testing.assert_allclose(gt.uv[[1, 3]], pts[[1, 3]], atol=1e-9)  # same camera: the identity
    shifted = Rig(K, np.eye(4), pose_rpy(0, 0, 0, 0, 0, np.radians(40.0)), rig.ambient)  # ambient looks 40 deg off
    gt = ground_truth_positions(points=pts, depth=depth, rig=shifted)
    score = score_pair(kpts1=pts, truth=gt)
    assert (score.matches, score.no_depth) == (5, 3)
    assert score.outside + score.scorable == 2
    with pytest.raises(ValueError, match=r"\[N x 2\]"):
        ground_truth_positions(points=pts[:, :1], depth=depth, rig=rig)


def test_panorama_errors_wrap_at_the_seam():
    truth = GroundTruth(uv=np.array([[511.8, 3.0], [5.0, 3.0]]), has_depth=np.ones(2, bool), inside=np.ones(2, bool))
    err = correspondence_errors(kpts1=np.array([[0.2, 3.0], [5.0, 7.0]]), truth=truth, wrap_width=512)
    np.testing.assert_allclose(err, [0.4, 4.0], atol=1e-9)
    summary = summarize([score_pair(kpts1=np.array([[0.2, 3.0], [5.0, 7.0]]), truth=truth, wrap_width=512)])
    assert (summary["precision1"], summary["precision5"], summary["correct_per_pair"]) == (50.0, 100.0, 1.0)


@pytest.fixture(scope="module")
def tidal_flat():
    if not (BAGS / "tidal_flat" / "sensors.yaml").is_file():
        pytest.skip("shipped tidal_flat bag missing")
    return load_rig(BAGS / "tidal_flat" / "sensors.yaml"), read_messages(
        BAGS / "tidal_flat", ("/gt/depth", "/gt/homography")
    )


def test_tidal_flat_depth_truth_agrees_with_the_gt_homography(tidal_flat):
    rig, msgs = tidal_flat
    assert not rig.ambient.panoramic and rig.ambient.width == 128
    pts = _pixels()
    errors, scorable = [], []
    for stamp, depth_msg in sorted(msgs["/gt/depth"].items())[::5]:
        gt = ground_truth_positions(points=pts, depth=image_array(depth_msg), rig=rig)
        H = np.asarray(msgs["/gt/homography"][stamp].h).reshape(3, 3)
        errors.append(np.linalg.norm(gt.uv - warp_points(H, pts), axis=1)[gt.scorable])
        scorable.append(gt.scorable.mean())
    errors = np.concatenate(errors)
    # The flat's relief (+-0.4 m, creeks 1.2 m deep at 50 m altitude) moves a point by ~0.01 px over the 0.3 m
    # camera-ambient baseline: the two ground truths agree far under 1 px everywhere the ambient view sees.
    assert min(scorable) > 0.5
    assert np.median(errors) < 0.01 and errors.max() < 0.05


@pytest.fixture(scope="module")
def harbor():
    if not (BAGS / "harbor" / "sensors.yaml").is_file():
        pytest.skip("shipped harbor bag missing")
    return load_rig(BAGS / "harbor" / "sensors.yaml"), read_messages(
        BAGS / "harbor", ("/gt/depth", "/lidar/points", "/gt/odom")
    )


def _sweep(rig, odom) -> np.ndarray:
    lin, ang = odom.twist.twist.linear, odom.twist.twist.angular
    return sweep_motion(rig=rig, velocity=[lin.x, lin.y, lin.z], angular_velocity=[ang.x, ang.y, ang.z])


def _lidar_returns(msg, columns: int, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(points [N x 3] in the lidar frame at their firing time, panorama pixels [N x 2] (column, ring))."""
    xyzt = cloud_fields(msg, ("x", "y", "z", "t")).astype(np.float64)
    raw = np.frombuffer(bytes(msg.data), np.uint8).reshape(-1, msg.point_step)
    offset = next(f.offset for f in msg.fields if f.name == "ring")
    ring = raw[:, offset : offset + 2].copy().view("<u2")[:, 0]
    return xyzt[:, :3], np.stack([np.rint(xyzt[:, 3] / period_s * columns), ring], axis=1)


def test_harbor_truth_lands_on_the_lidar_returns(harbor):
    """Every LiDAR return the camera sees (its depth there agrees) is a scene point with a known panorama pixel:
    its ring and firing column. Its camera pixel's depth-based ground truth must land on that pixel."""
    rig, msgs = harbor
    assert rig.ambient.panoramic and (rig.ambient.width, rig.ambient.height) == (512, 16)
    errors, static = [], []
    for stamp, depth_msg in sorted(msgs["/gt/depth"].items())[::4]:
        sweep = _sweep(rig, msgs["/gt/odom"][stamp])
        xyz, pixel = _lidar_returns(msgs["/lidar/points"][stamp], 512, rig.ambient.scan_period_s)
        poses = interpolate_poses(np.eye(4), sweep, pixel[:, 0] / 512)  # firing pose in the stamp's lidar frame
        x_cam = transform_points(invert(rig.ambient_from_camera), np.einsum("nij,nj->ni", poses[:, :3, :3], xyz)
                                 + poses[:, :3, 3])  # fmt: skip
        front = x_cam[:, 2] > 1.0
        uv0 = (x_cam[front] @ rig.camera_k.T)[:, :2] / x_cam[front, 2:3]
        depth = image_array(depth_msg)
        seen, valid = camera_points(points=uv0, depth=depth, camera_k=rig.camera_k)
        visible = valid & (np.abs(seen[:, 2] - x_cam[front, 2]) < 0.02 * x_cam[front, 2])
        gt = ground_truth_positions(points=uv0[visible], depth=depth, rig=rig, sweep=sweep)
        still = ground_truth_positions(points=uv0[visible], depth=depth, rig=rig)
        assert gt.scorable.all()
        errors.append(np.linalg.norm(gt.uv - pixel[front][visible], axis=1))
        static.append(np.linalg.norm(still.uv - pixel[front][visible], axis=1))
    errors, static = np.concatenate(errors), np.concatenate(static)
    assert len(errors) > 300
    assert np.median(errors) < 0.01 and errors.max() < 0.2  # range noise (2 cm) is what is left
    assert static.max() > 0.3  # without the sweep's motion the truth is off by a good part of a pixel


def test_twist_sweep_matches_the_simulator_trajectory(harbor):
    from seafuse_bags.sim import make_scene
    from seafuse_bags.sim.presets import SHIPPED, preset_config

    rig, msgs = harbor
    scene = make_scene("harbor", seed=SHIPPED["harbor"][0], config=preset_config("harbor", "shipped"))
    pts = _pixels(step=4.0)
    worst = 0.0
    for stamp, depth_msg in sorted(msgs["/gt/depth"].items())[::8]:
        start, end = (
            scene.platform(t)[0] @ rig.base_to_ambient for t in (stamp * 1e-9, stamp * 1e-9 + rig.ambient.scan_period_s)
        )
        depth = image_array(depth_msg)
        exact = ground_truth_positions(points=pts, depth=depth, rig=rig, sweep=invert(start) @ end)
        gt = ground_truth_positions(points=pts, depth=depth, rig=rig, sweep=_sweep(rig, msgs["/gt/odom"][stamp]))
        both = gt.scorable & exact.scorable  # a point on the panorama's lowest edge may fall either side
        assert both.sum() > 100 and np.mean(gt.scorable == exact.scorable) > 0.99
        worst = max(worst, float(np.abs(gt.uv - exact.uv)[both].max()))
        assert stamp_ns(msgs["/gt/odom"][stamp]) == stamp
    assert worst < 0.02
