import dataclasses

import cv2
import numpy as np
import pytest
import torch

from seafuse_fusion.matcher.dense_search import DenseSearchConfig
from seafuse_fusion.matcher.distill import (
    DistillConfig,
    distill,
    distill_loss,
    load_teacher,
    random_canvas,
    save_search_net,
)
from seafuse_fusion.matcher.matching_config import MatchingConfig
from seafuse_fusion.matcher.model import LocalFeatureNet
from seafuse_fusion.matcher.pipeline import CrossModalPipeline
from seafuse_fusion.matcher.weights import DEFAULT_CHECKPOINT, load_net, load_search_net
from tests.seafuse_fusion.matcher.equivariant import smooth_image


def _smooth_image(seed: int, shape=(96, 128)) -> np.ndarray:
    return smooth_image(*shape, seed=seed).clip(0, 1)  # a grey image in [0, 1], as the pipeline prepares them


def test_two_iteration_distillation_smoke(tmp_path):
    cfg = DistillConfig(steps=2, batch=2, crop=64, side=96, threads=1)
    out = distill(cfg, images=[_smooth_image(0), _smooth_image(1)], out=tmp_path / "s.pt", log_every=1)
    rows = [row for row in out["history"] if "loss" in row]
    assert len(rows) == 2 and all(np.isfinite(row["loss"]) and 0 <= row["loss"] <= 2 for row in rows)
    ckpt = torch.load(tmp_path / "s.pt", weights_only=True)
    assert set(ckpt) == {"model", "config", "train"} and ckpt["config"] == {"dim": 64, "width": 16}
    loaded = load_search_net(tmp_path / "s.pt")
    image = torch.from_numpy(_smooth_image(2))[None, None]
    with torch.no_grad():
        assert torch.equal(loaded.describe(image), out["net"].describe(image))


def test_the_loss_is_zero_for_the_teacher_itself_and_not_for_a_random_student():
    teacher = load_teacher(DEFAULT_CHECKPOINT)
    copy = LocalFeatureNet(64, 32).eval()
    copy.load_state_dict(load_net().local.state_dict())
    rng = np.random.default_rng(0)
    pieces = [random_canvas(rng, _smooth_image(seed), 64) for seed in range(3)]
    images = torch.from_numpy(np.stack([p for p, _ in pieces]))[:, None]
    masks = torch.from_numpy(np.stack([m for _, m in pieces]))[:, None]
    with torch.no_grad():
        assert float(distill_loss(copy, teacher, images, masks)) < 1e-5
        torch.manual_seed(0)
        assert float(distill_loss(LocalFeatureNet(64, 16).eval(), teacher, images, masks)) > 0.2


def test_random_canvas_is_standardised_before_the_turn_and_masks_the_cut_corners():
    rng = np.random.default_rng(4)
    image, mask = random_canvas(rng, _smooth_image(5, (128, 128)), 128)
    assert image.shape == mask.shape == (128, 128) and image.dtype == np.float32
    assert 0.3 < mask.mean() < 1.0  # a turn of a square image cuts its corners (the angle is random)
    outside = cv2.dilate(mask, np.ones((5, 5), np.uint8)) == 0  # clear of the interpolated edge
    assert outside.any() and np.abs(image[outside]).max() < 1e-6  # 0: the standardised image's mean


def test_a_search_network_with_the_teachers_weights_gives_the_teachers_fits(tmp_path):
    """The wiring of `dense.network`: a search network that is the primary local head gives the fit of the
    search without it, and a narrower one is the network the search runs."""
    copy = LocalFeatureNet(64, 32)
    copy.load_state_dict(load_net().local.state_dict())
    save_search_net(copy.eval(), dataclasses.replace(DistillConfig(), width=32), tmp_path / "same.pt", [])
    torch.manual_seed(1)
    save_search_net(LocalFeatureNet(64, 16).eval(), DistillConfig(), tmp_path / "random.pt", [])
    rng = np.random.default_rng(7)
    image0 = _smooth_image(8, (128, 128))
    image1 = np.rot90(1.0 - image0).copy() + rng.normal(0, 0.01, image0.shape).astype(np.float32)
    small = {"max_side": 128, "rotations": (0.0, 90.0, 180.0, 270.0)}
    results = [
        CrossModalPipeline(MatchingConfig(**small, dense=DenseSearchConfig(network=network))).match(image0, image1)
        for network in ("", str(tmp_path / "same.pt"))
    ]
    assert np.allclose(results[0].homography.H, results[1].homography.H, atol=1e-6)
    assert results[0].verify_score == pytest.approx(results[1].verify_score, abs=1e-6)
    narrow = DenseSearchConfig(network=str(tmp_path / "random.pt"), precision="float32")
    pipe = CrossModalPipeline(MatchingConfig(**small, dense=narrow))
    assert pipe.search_local is not pipe.dense_local and pipe.search_local.encoder[0][0].out_channels == 8
