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


def test_validation_and_test_pairs_are_refused():
    for held_out in (35, 45):
        with pytest.raises(ValueError, match="31-40 validate and 41-60 test"):
            TrainConfig(pairs=(1, held_out)).validate()
    TrainConfig(pairs=tuple(range(1, 31))).validate()


def test_training_pairs_have_consistent_ground_truth():
    rng = np.random.default_rng(3)
    pair = make_training_pair(rng, _samples()[0], size=64, same_modality_prob=0.0)
    b = batch_tensors([pair])
    xy = torch.stack(torch.meshgrid(torch.arange(8), torch.arange(8), indexing="xy"), -1).reshape(1, -1, 2) * 8 + 3.5
    identity = gt_matches(xy.float(), xy.float(), torch.eye(3)[None], 64)
    assert torch.equal(identity[0], torch.arange(64))  # identity H: every cell matches itself
    assert b["image0"].shape == (1, 1, 64, 64) and b["H"].shape == (1, 3, 3)
