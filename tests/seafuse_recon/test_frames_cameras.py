"""Frame selection, SE(3) exponential and RPE."""

import cv2
import numpy as np
import torch
from scipy.linalg import expm

from seafuse_recon.cameras import relative_pose_error, se3_exp
from seafuse_recon.config import FrameSelectConfig
from seafuse_recon.frames import FrameSelector, noise_sigma


def test_se3_exp_matches_matrix_exponential():
    xi = torch.tensor([[0.1, -0.2, 0.3, 0.05, -0.4, 0.2], [0, 0, 0, 0, 0, 0]], dtype=torch.float64)
    out = se3_exp(xi).numpy()
    for i in range(2):
        rho, phi = xi[i, :3].numpy(), xi[i, 3:].numpy()
        w = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
        m = np.zeros((4, 4))
        m[:3, :3], m[:3, 3] = w, rho
        assert np.allclose(out[i], expm(m), atol=1e-9)


def test_relative_pose_error():
    poses = np.stack([np.eye(4)] * 3)
    poses[1, 0, 3], poses[2, 0, 3] = 1.0, 2.0
    assert relative_pose_error(poses, poses) == (0.0, 0.0)
    noisy = poses.copy()
    noisy[1, 1, 3] = 0.1
    rot, trans = relative_pose_error(noisy, poses)
    assert rot < 1e-6 and np.isclose(trans, 0.1)


def test_blur_and_noise_rejection_and_keyframes():
    rng = np.random.default_rng(0)
    sharp = (rng.random((60, 80, 3)) > 0.5).astype(np.uint8) * 200
    sharp = cv2.resize(
        cv2.resize(sharp, (20, 15), interpolation=cv2.INTER_NEAREST), (80, 60), interpolation=cv2.INTER_NEAREST
    )
    sel = FrameSelector(FrameSelectConfig(min_translation_m=0.5, max_keyframes=3, max_noise=20.0))
    poses = [np.eye(4) for _ in range(6)]
    for i, p in enumerate(poses):
        p[0, 3] = i * 1.0
    for p in poses[:3]:
        assert sel.decide(sharp, p).keyframe
    blurred = cv2.GaussianBlur(sharp, (15, 15), 5)
    assert sel.decide(blurred, poses[3]).reason == "blurred"
    noisy = np.clip(sharp + rng.normal(0, 40, sharp.shape), 0, 255).astype(np.uint8)
    assert noise_sigma(noisy) > noise_sigma(sharp) + 10
    assert sel.decide(noisy, poses[3]).reason == "noisy"
    assert sel.decide(sharp, poses[0]).reason == "not novel"
    d = sel.decide(sharp, poses[4])
    assert d.keyframe and d.drop_index is not None and len(sel.poses) == 3
