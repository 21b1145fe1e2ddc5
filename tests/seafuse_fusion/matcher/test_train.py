import numpy as np
import pytest
import torch

from seafuse_fusion.matcher.data import PairSample, make_training_pair
from seafuse_fusion.matcher.matching_config import load_profile
from seafuse_fusion.matcher.model import ModelConfig
from seafuse_fusion.matcher.pipeline import CrossModalPipeline
from seafuse_fusion.matcher.train import TrainConfig, batch_tensors, gt_matches, train


def _samples():
    rng = np.random.default_rng(0)
    img = (rng.random((96, 128, 3)) * 255).astype(np.uint8)
    other = (255 - img[..., 0]).astype(np.uint8)  # a "modality" with inverted contrast, identity GT
    return [PairSample(1, img, other, np.eye(3))]


def test_two_iteration_training_smoke(tmp_path):
    cfg = TrainConfig(model=ModelConfig(layers=1), steps=2, batch=2, crop=64, threads=1)
    out = train(cfg, samples=_samples(), out=tmp_path / "m.pt", log_every=1)
    rows = [r for r in out["history"] if "total" in r]
    assert len(rows) == 2 and all(np.isfinite(r["total"]) for r in rows)
    ckpt = torch.load(tmp_path / "m.pt", weights_only=True)
    assert set(ckpt) == {"model", "config", "train"} and ckpt["train"]["steps"] == 2
    pipe = CrossModalPipeline(
        load_profile("paper000", checkpoint=str(tmp_path / "m.pt"), max_side=64, rotations=(0.0,))
    )
    res = pipe.match(_samples()[0].image0, _samples()[0].image1)  # runs; an untrained net may fail the fit
    assert res.kpts0.shape == res.kpts1.shape and res.kpts0.shape[1] == 2


def test_test_split_is_refused():
    with pytest.raises(ValueError, match="test split"):
        TrainConfig(pairs=(1, 45)).validate()


def test_training_pairs_have_consistent_ground_truth():
    rng = np.random.default_rng(3)
    pair = make_training_pair(rng, _samples()[0], size=64, same_modality_prob=0.0)
    b = batch_tensors([pair])
    xy = torch.stack(torch.meshgrid(torch.arange(8), torch.arange(8), indexing="xy"), -1).reshape(1, -1, 2) * 8 + 3.5
    identity = gt_matches(xy.float(), xy.float(), torch.eye(3)[None], 64)
    assert torch.equal(identity[0], torch.arange(64))  # identity H: every cell matches itself
    assert b["image0"].shape == (1, 1, 64, 64) and b["H"].shape == (1, 3, 3)


def test_quarter_turn_loss_is_zero_only_for_equivariant_descriptors():
    """The shipped network is far from equivariant to quarter turns (0.28 on real images, docs/history/matcher.md
    "Faster FFT search, quarter turns tried"); a network whose every cell gets the same descriptor is."""
    import torch.nn.functional as F  # noqa: N812

    from seafuse_fusion.matcher.train import quarter_turn_loss
    from seafuse_fusion.matcher.weights import load_net

    torch.manual_seed(0)
    images = F.interpolate(torch.rand(2, 1, 12, 12), size=(96, 96), mode="bicubic", align_corners=False)
    net = load_net().local.eval()
    with torch.no_grad():
        turned = [float(quarter_turn_loss(net, images, k)) for k in (1, 2, 3)]
        for module in net.modules():  # weights zeroed: every cell's descriptor is the same bias vector
            if isinstance(module, torch.nn.Conv2d):
                module.weight.zero_()
        constant = float(quarter_turn_loss(net, images, 1))
    assert min(turned) > 0.05
    assert constant == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("groups", [1, 4])
def test_two_iteration_training_with_the_equivariance_loss(tmp_path, groups):
    model = ModelConfig(layers=1, turn_groups=groups)
    cfg = TrainConfig(model=model, steps=2, batch=2, crop=64, threads=1, equivariance=1.0)
    rows = [r for r in train(cfg, samples=_samples(), log_every=1)["history"] if "total" in r]
    assert len(rows) == 2 and all(np.isfinite(r["quarter"]) and r["quarter"] >= 0 for r in rows)
    assert all(r["total"] > r["quarter"] for r in rows)  # the quarter-turn term is part of the total
    with pytest.raises(ValueError, match="equivariance"):
        TrainConfig(equivariance=-1.0).validate()
    with pytest.raises(ValueError, match="turn_groups"):
        ModelConfig(turn_groups=3).validate()
