"""Measured clouds for the consecutive-frame Chamfer loss (paper 004 eq. 11): back-projection,
normals, the point-to-plane residual, and the pose gradient it gives the trainer."""

import numpy as np
import pytest
import torch

from seafuse_common.config import from_flat
from seafuse_recon.cameras import relative_pose_error, se3_exp
from seafuse_recon.config import ReconConfig
from seafuse_recon.data import Frame, back_project
from seafuse_recon.frame_clouds import camera_cloud, estimate_normals
from seafuse_recon.losses import chamfer_loss, plane_chamfer_loss

K = np.array([20.0, 20.0, 16.0, 12.0])  # fx fy cx cy of a 32 x 24 image


def nadir_pose(x: float, height: float = 10.0) -> np.ndarray:
    """Camera at (x, 0, height) looking straight down (optical z = world -z)."""
    c2w = np.eye(4)
    c2w[:3, :3] = np.diag([1.0, -1.0, -1.0])
    c2w[:3, 3] = [x, 0.0, height]
    return c2w


def terrain(x, y):
    """Ground height with relief in both directions, so that a cloud of it pins all six DOF."""
    return 0.8 * np.sin(0.6 * x) * np.cos(0.5 * y)


def ground_depth(c2w: np.ndarray, shape=(24, 32)) -> np.ndarray:
    """z-depth of the terrain seen by this camera (fixed-point ray march; rays are near vertical)."""
    v, u = np.mgrid[: shape[0], : shape[1]] + 0.5
    d_cam = np.stack([(u - K[2]) / K[0], (v - K[3]) / K[1], np.ones_like(u)], -1)
    d_world = d_cam @ c2w[:3, :3].T
    o = c2w[:3, 3]
    t = np.full(shape, o[2] / -d_world[..., 2].mean())
    for _ in range(60):  # (o + t d)_z = terrain((o + t d)_xy)
        x, y = o[0] + t * d_world[..., 0], o[1] + t * d_world[..., 1]
        t = (terrain(x, y) - o[2]) / d_world[..., 2]
    return t.astype(np.float32)  # t along d_cam (z = 1) is the z-depth


def test_back_project_puts_pixel_centres_at_their_depth():
    depth = np.zeros((24, 32), np.float32)
    depth[2, 5] = 4.0
    frame = Frame(image=np.zeros((24, 32, 3), np.uint8), intrinsics=K, c2w=np.eye(4), depth=depth)
    np.testing.assert_allclose(back_project(frame), [[(5.5 - 16) / 20 * 4, (2.5 - 12) / 20 * 4, 4.0]])


def test_normals_of_a_tilted_plane():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-5, 5, (200, 2))
    points = np.c_[xy, 0.5 * xy[:, 0] - 0.2 * xy[:, 1]]
    expected = np.array([0.5, -0.2, -1.0]) / np.linalg.norm([0.5, -0.2, -1.0])
    np.testing.assert_allclose(np.abs(estimate_normals(points) @ expected), 1.0, atol=1e-6)


def test_plane_chamfer_sees_offsets_along_the_normal_only():
    grid = np.stack(np.meshgrid(np.arange(10.0), np.arange(10.0)), -1).reshape(-1, 2)
    a = torch.tensor(np.c_[grid, np.zeros(100)], dtype=torch.float32)
    normals = torch.tensor([[0.0, 0.0, 1.0]]).expand(100, 3)
    sliding = a + torch.tensor([0.5, 0.3, 0.0])  # other samples of the same plane
    lifted = a + torch.tensor([0.0, 0.0, 0.25])
    assert plane_chamfer_loss(a, normals, sliding, normals).item() == pytest.approx(0.0, abs=1e-6)
    assert chamfer_loss(a, sliding).item() > 0.5  # the point-to-point form pulls samples together
    assert plane_chamfer_loss(a, normals, lifted, normals).item() == pytest.approx(0.25, abs=1e-6)


def test_chamfer_term_pulls_a_tilted_frame_back_onto_its_neighbour():
    cfg = from_flat(ReconConfig, {"pose.refine": True, "loss.chamfer_weight": 1.0, "loss.chamfer_pairs": 1,
                                  "field.num_levels": 4, "field.log2_hashmap_size": 12, "threads": 1})  # fmt: skip
    from seafuse_recon.trainer import Trainer

    gt = [nadir_pose(0.0), nadir_pose(2.0)]
    tilt = se3_exp(torch.tensor([[0.0, 0.0, 0.0, np.radians(2.0), 0.0, 0.0]], dtype=torch.float64))[0].numpy()
    start = [gt[0], gt[1] @ tilt]
    frames = [
        Frame(image=np.zeros((24, 32, 3), np.uint8), intrinsics=K, c2w=c, depth=ground_depth(g), gt_c2w=g, stamp_ns=i)
        for i, (c, g) in enumerate(zip(start, gt))
    ]
    trainer = Trainer.from_frames(cfg, frames)
    assert camera_cloud(frames[0], max_points=50) is not None
    before = relative_pose_error(np.stack(start), np.stack(gt))[0]
    optimiser = torch.optim.Adam([trainer.pose_xi], lr=2e-3)
    for _ in range(80):
        optimiser.zero_grad()
        trainer._chamfer_term(trainer._cloud_order(), extent=20.0).backward()
        optimiser.step()
    after = relative_pose_error(np.stack([trainer.frame_pose(s) for s in (0, 1)]), np.stack(gt))[0]
    assert before == pytest.approx(2.0, abs=1e-6)
    assert after < 0.2, after
