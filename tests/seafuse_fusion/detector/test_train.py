"""2-iteration CPU training smoke test of every configuration (full and the Table 6 ablations),
checkpoint round trip, determinism and the losses."""

import dataclasses
import math

import numpy as np
import pytest
import torch

from seafuse_common.config import ConfigError
from seafuse_fusion.detector.augment import camera_projection
from seafuse_fusion.detector.bev_point import encode
from seafuse_fusion.detector.config import DetectorConfig, TrainConfig
from seafuse_fusion.detector.dataset import DetectionDataset
from seafuse_fusion.detector.infer import Detector, load_checkpoint, to_tensors
from seafuse_fusion.detector.losses import box_loss, box_quality, ciou_loss
from seafuse_fusion.detector.model import MobileSelfAttention, RCFFree
from seafuse_fusion.detector.train import load_grown, refresh_batchnorm, train, training_samples
from tests.seafuse_fusion.detector.synthetic import synthetic_frames

VARIANTS = {
    "full": {},
    "no_mam": {"use_mam": False},
    "concat_fusion": {"fusion": "concat"},
    "camera_only": {"use_radar": False},
    "calibrated_lift": {"lift": "calibrated"},  # the bench's calibration-dependent baseline
    "full_320x240": {"image_width": 320, "image_height": 240},  # the shipped checkpoint's input size
}


def variant(name: str) -> DetectorConfig:
    cfg = DetectorConfig()
    return dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, **VARIANTS[name]))


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_two_iteration_training(name, tmp_path):
    torch.set_num_threads(1)
    cfg = variant(name)
    frames = synthetic_frames(6, cfg)
    out = tmp_path / "ck.pt"
    before = {k: v.clone() for k, v in RCFFree(cfg).state_dict().items()}
    model, hist = train(frames[:4], frames[4:], cfg=cfg, tcfg=TrainConfig(epochs=1, batch_size=2, max_iters=2, threads=1),
                        out=out, log=lambda _m: None)  # fmt: skip
    assert hist["step"] == [1, 2]
    assert all(np.isfinite(v).all() for v in hist["loss"].values())
    assert hist["loss"]["box"][0] > 0 and hist["loss"]["fv_mask"][0] > 0
    changed = [k for k, v in model.state_dict().items() if v.dtype.is_floating_point and not torch.equal(v, before[k])]
    assert changed
    assert out.exists() and out.with_suffix(".png").stat().st_size > 1000
    loaded, cfg2, meta = load_checkpoint(out)
    assert cfg2 == cfg and meta["steps"] == 2
    det = Detector(loaded, cfg2)
    calib = (
        {"projection": camera_projection(frames[0]["camera_k"], frames[0]["ext_camera"])}
        if name == "calibrated_lift"
        else {}
    )
    res = det.detect(np.zeros((240, 320, 3), np.uint8), frames[0]["radar"], **calib)
    assert res.camera_only is False
    if cfg.model.use_radar:
        assert Detector(loaded, cfg2).detect(np.zeros((240, 320, 3), np.uint8), None, **calib).camera_only


def test_training_is_deterministic(tmp_path):
    torch.set_num_threads(1)
    cfg = variant("full")
    frames = synthetic_frames(4, cfg)
    tcfg = TrainConfig(epochs=1, batch_size=2, max_iters=2, threads=1, seed=3)
    a, _ = train(frames, [], cfg=cfg, tcfg=tcfg, log=lambda _m: None)
    b, _ = train(frames, [], cfg=cfg, tcfg=tcfg, log=lambda _m: None)
    for (ka, va), (_, vb) in zip(a.state_dict().items(), b.state_dict().items()):
        assert torch.equal(va, vb), ka


def test_ema_weights_are_the_average_of_the_steps(tmp_path):
    torch.set_num_threads(1)
    cfg = variant("full")
    frames = synthetic_frames(6, cfg)
    quiet = {"cfg": cfg, "log": lambda _m: None}
    tcfg = TrainConfig(epochs=1, batch_size=2, max_iters=2, threads=1, seed=3)
    first, _ = train(frames[:4], [], tcfg=dataclasses.replace(tcfg, max_iters=1), **quiet)
    last, _ = train(frames[:4], [], tcfg=tcfg, **quiet)
    averaged, hist = train(frames[:4], frames[4:], tcfg=dataclasses.replace(tcfg, ema_decay=0.9), **quiet)
    # AveragedModel copies the weights after step 1, then averages: 0.9 * step 1 + 0.1 * step 2.
    w1, w2 = first.state_dict(), last.state_dict()
    for name, value in averaged.named_parameters():
        assert torch.allclose(value, 0.9 * w1[name] + 0.1 * w2[name], atol=1e-6), name
    # Its BatchNorm statistics are its own (one pass over the training samples), not the last step's.
    stats = {k: v.clone() for k, v in averaged.state_dict().items() if "running_var" in k}
    assert any(not torch.allclose(v, w2[k]) for k, v in stats.items())
    refresh_batchnorm(averaged, training_samples(frames[:4], cfg, tcfg, seed=tcfg.seed + 1), tcfg)
    for k, v in averaged.state_dict().items():
        if k in stats:
            torch.testing.assert_close(v, stats[k])
    assert len(hist["val_map_last_step"]) == len(hist["val_map"]) == 1
    with pytest.raises(ConfigError):
        dataclasses.replace(tcfg, ema_decay=0.5).validate()


def test_dataset_targets_and_flip():
    cfg = variant("full")
    frame = synthetic_frames(1, cfg)[0]
    item = DetectionDataset([frame], cfg)[0]
    index = item["index"]
    assert set(index.unique().tolist()) == {-1, 0, 1}
    # Centre cells belong to their own box; the 8 x 3 m boat also owns interior cells.
    g = cfg.grid
    for i, b in enumerate(frame["boxes"]):
        assert index[int((g.x_max - b[0]) // g.cell), int((g.y_half - b[1]) // g.cell)] == i
    assert int((index == 0).sum()) > int((index == 1).sum()) >= 1
    assert set(item["bev_label"].unique().tolist()) == {0, 1, 2}
    assert item["fv_label"].max() >= 1
    assert item["raster"].shape == (3, cfg.encoder.size, cfg.encoder.size)
    flipped = DetectionDataset([frame], cfg, flip=True, seed=1)
    items = [flipped[0] for _ in range(8)]
    assert any(torch.equal(i["raster"], item["raster"].flip(-1)) for i in items)


def test_ciou_loss_properties():
    t = torch.tensor([[0.0, 0.0, 4.0, 2.0]])
    assert ciou_loss(t, t).item() == pytest.approx(0.0, abs=1e-6)
    near, far = torch.tensor([[0.5, 0.0, 4.0, 2.0]]), torch.tensor([[6.0, 0.0, 4.0, 2.0]])
    assert 0 < ciou_loss(near, t).item() < 1 < ciou_loss(far, t).item()


def test_mobile_self_attention_is_linear_in_tokens():
    mam = MobileSelfAttention(8)
    x = torch.randn(2, 8, 3, 5)
    y = mam(x)
    assert y.shape == x.shape
    # Context is a single softmax-weighted vector: permuting tokens permutes outputs.
    perm = torch.randperm(15)
    xp = x.flatten(2)[:, :, perm].reshape(2, 8, 3, 5)
    torch.testing.assert_close(mam(xp).flatten(2), y.flatten(2)[:, :, perm])


def test_box_quality_matches_hand_computed_overlaps():
    # target: 8 x 2 m boat at (10, 0) heading 30 deg; a 1 x 1 m buoy at (5, 5) with an arbitrary yaw.
    boat = torch.tensor([[10.0, 0.0, 0.0, 8.0, 2.0, 2.0, math.radians(30), 0.0]])
    buoy = torch.tensor([[5.0, 5.0, 0.0, 1.0, 1.0, 1.6, 0.7, 1.0]])
    same = torch.tensor([[10.0, 0.0, 8.0, 2.0, math.radians(30)]])
    assert box_quality(same, boat).item() == pytest.approx(1.0)
    # Shifted by half its length along its heading: overlap 4 x 2 of a union 24 m^2.
    along = same.clone()
    along[0, :2] += 4.0 * torch.tensor([math.cos(math.radians(30)), math.sin(math.radians(30))])
    assert box_quality(along, boat).item() == pytest.approx(8 / 24, rel=1e-5)
    # The box turned by pi is the same box; turned by pi/2 it is not, unless it is a square.
    flipped = same.clone()
    flipped[0, 4] += math.pi
    assert box_quality(flipped, boat).item() == pytest.approx(1.0, abs=1e-6)
    crossed = same.clone()
    crossed[0, 4] += math.pi / 2
    assert box_quality(crossed, boat).item() == pytest.approx(0.0, abs=1e-6)
    square = torch.tensor([[5.0, 5.0, 1.0, 1.0, 0.7 + math.pi / 2]])
    assert box_quality(square, buoy).item() == pytest.approx(1.0, abs=1e-6)
    # Same for the yaw term of the box loss: zero for the square turned by pi/2.
    ones = torch.ones(1)
    assert box_loss(square, buoy[:, 2], buoy[:, 5] * ones, buoy).item() == pytest.approx(0.0, abs=1e-5)
    assert box_loss(crossed, boat[:, 2], boat[:, 5] * ones, boat).item() > 1.0


def test_mount_jitter_moves_the_image_not_the_boxes():
    cfg = variant("full")
    frame = synthetic_frames(1, cfg)[0]
    plain = DetectionDataset([frame], cfg)[0]
    jittered = DetectionDataset([frame], cfg, mount_noise_deg=3.0, seed=2)[0]
    assert not torch.equal(plain["image"], jittered["image"])
    assert torch.equal(plain["boxes"], jittered["boxes"]) and torch.equal(plain["bev_label"], jittered["bev_label"])
    assert torch.equal(plain["raster"], jittered["raster"])


def test_training_starts_from_an_init_checkpoint(tmp_path):
    torch.set_num_threads(1)
    cfg = variant("full")
    frames = synthetic_frames(4, cfg)
    first = tmp_path / "first.pt"
    train(frames, [], cfg=cfg, tcfg=TrainConfig(epochs=1, batch_size=2, max_iters=2, threads=1), out=first,
          log=lambda _m: None)  # fmt: skip
    start, _, _ = load_checkpoint(first)
    tiny = TrainConfig(epochs=1, batch_size=2, max_iters=1, threads=1, lr=1e-12, weight_decay=0.0, init=str(first))
    model, _ = train(frames, [], cfg=cfg, tcfg=tiny, log=lambda _m: None)
    for k, v in model.state_dict().items():
        if v.dtype.is_floating_point and "running" not in k:
            assert torch.allclose(v, start.state_dict()[k], atol=1e-6), k
    with pytest.raises(ValueError, match="config differs"):
        train(frames, [], cfg=variant("no_mam"), tcfg=tiny, log=lambda _m: None)


def test_init_grows_the_radar_input_for_an_rcs_channel(tmp_path):
    """A doppler-raster checkpoint starts a doppler + rcs network: same outputs until the rcs weights train."""
    torch.set_num_threads(1)
    cfg = variant("full")
    both = dataclasses.replace(cfg, encoder=dataclasses.replace(cfg.encoder, value_channel="both"))
    frames = synthetic_frames(4, cfg)
    first = tmp_path / "first.pt"
    train(frames, [], cfg=cfg, tcfg=TrainConfig(epochs=1, batch_size=2, max_iters=2, threads=1), out=first,
          log=lambda _m: None)  # fmt: skip
    start, _, _ = load_checkpoint(first)
    grown = RCFFree(both).eval()
    load_grown(grown, start.state_dict())
    image = frames[0]["image"][None]
    with torch.no_grad():
        old = start(*to_tensors(image, encode(frames[0]["radar"], cfg.encoder)[None]))
        new = grown(*to_tensors(image, encode(frames[0]["radar"], both.encoder)[None]))
    assert old.keys() == new.keys()
    for key in old:
        torch.testing.assert_close(new[key], old[key], atol=1e-5, rtol=1e-5)
    first_conv = next(k for k, v in grown.state_dict().items() if k.startswith("radar.") and v.dim() == 4)
    assert grown.state_dict()[first_conv].shape[1] == 4 and not grown.state_dict()[first_conv][:, 3].any()
    # Two steps of the 4-channel configuration from that init train the rcs weights.
    tcfg = TrainConfig(epochs=1, batch_size=2, max_iters=2, threads=1, init=str(first))
    model, hist = train(frames, [], cfg=both, tcfg=tcfg, log=lambda _m: None)
    assert hist["step"] == [1, 2] and model.state_dict()[first_conv][:, 3].abs().sum() > 0
    with pytest.raises(ValueError, match="cannot grow"):
        load_grown(start, grown.state_dict())  # 4 -> 3 input channels is not a growth
    # doppler -> rcs would feed the doppler weights another quantity: refused.
    rcs = dataclasses.replace(cfg, encoder=dataclasses.replace(cfg.encoder, value_channel="rcs"))
    with pytest.raises(ValueError, match="config differs"):
        train(frames, [], cfg=rcs, tcfg=tcfg, log=lambda _m: None)


def test_radar_dropout_empties_the_radar_only():
    cfg = variant("full")
    frame = synthetic_frames(1, cfg)[0]
    plain = DetectionDataset([frame], cfg)[0]
    assert plain["raster"].abs().sum() > 0
    dropped = DetectionDataset([frame], cfg, radar_dropout=0.999, seed=2)[0]
    assert torch.equal(dropped["raster"], torch.zeros_like(plain["raster"]))  # an empty cloud's encoding
    assert torch.equal(plain["image"], dropped["image"]) and torch.equal(plain["boxes"], dropped["boxes"])
    # Off (the default), it draws nothing: a seeded dataset flips exactly when its generator's
    # successive draws say so, as before the option existed (the shipped recipes replay unchanged).
    data = DetectionDataset([frame], cfg, flip=True, seed=5)
    flipped = [torch.equal(data[0]["image"], plain["image"].flip(-1)) for _ in range(12)]
    draws = np.random.default_rng(5).random(12) < 0.5
    assert flipped == draws.tolist() and 0 < sum(flipped) < 12
    with pytest.raises(ConfigError, match="radar_dropout"):
        TrainConfig(radar_dropout=1.0).validate()
