"""RCF-Free reads no calibration; the calibrated-lift baseline samples the pixels its calibration projects to."""

import dataclasses

import numpy as np
import pytest
import torch
import torch.nn.functional as F  # noqa: N812

from seafuse_fusion.detector.augment import camera_projection, flipped_projection
from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.evaluate import perturbed_extrinsics, projections
from seafuse_fusion.detector.model import RCFFree
from tests.seafuse_fusion.detector.synthetic import synthetic_frames


def calibrated() -> DetectorConfig:
    cfg = DetectorConfig()
    return dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, lift="calibrated"))


def project(frame: dict, point: np.ndarray) -> np.ndarray:
    """Pixel of a base_link point, written out as the late fusion does it (camera pose R, t in base_link)."""
    cam = (point - frame["ext_camera"][:3, 3]) @ frame["ext_camera"][:3, :3]
    uvw = frame["camera_k"] @ cam
    return uvw[:2] / uvw[2]


def test_camera_projection_and_its_mirror():
    frame = synthetic_frames(1, DetectorConfig())[0]
    p = camera_projection(frame["camera_k"], frame["ext_camera"])
    point = np.array([25.0, 4.0, 0.7])
    uvw = p @ np.r_[point, 1.0]
    np.testing.assert_allclose(uvw[:2] / uvw[2], project(frame, point), atol=1e-3)
    width = frame["image"].shape[1]
    mirrored = flipped_projection(p, width) @ np.r_[point * [1, -1, 1], 1.0]
    u, v = project(frame, point)
    np.testing.assert_allclose(mirrored[:2] / mirrored[2], [width - 1 - u, v], atol=1e-3)


def test_calibrated_lift_samples_the_projected_pixel():
    cfg = calibrated()
    frame = synthetic_frames(1, cfg)[0]
    lift = RCFFree(cfg).lift
    grid = lift.sample_grid(projections([frame]))  # [1 x Nh x Gx x Gy x 2]
    # Features that hold the image column / row of their own centre: bilinear sampling returns the
    # projected pixel wherever the 2 x 2 neighbourhood lies inside the map.
    hf, wf = cfg.model.image_height // 8, cfg.model.image_width // 8
    rows, cols = torch.meshgrid(torch.arange(hf) * 8 + 3.5, torch.arange(wf) * 8 + 3.5, indexing="ij")
    feat = torch.stack([cols, rows])[None].float()
    _, nh, gx, gy, _ = grid.shape
    uv = F.grid_sample(feat, grid.reshape(1, nh * gx, gy, 2), align_corners=False).reshape(2, nh, gx, gy)
    g = cfg.grid
    checked = 0
    for h, z in enumerate(cfg.model.lift_heights_m):
        for i in range(0, gx, 3):
            for j in range(0, gy, 3):
                point = np.array([g.x_max - (i + 0.5) * g.cell, g.y_half - (j + 0.5) * g.cell, z])
                u, v = project(frame, point)
                if 8 <= u <= cfg.model.image_width - 8 and 8 <= v <= cfg.model.image_height - 8:
                    assert uv[0, h, i, j].item() == pytest.approx(u, abs=1e-3)
                    assert uv[1, h, i, j].item() == pytest.approx(v, abs=1e-3)
                    checked += 1
                elif not (-8 <= u <= cfg.model.image_width + 8):
                    assert grid[0, h, i, j, 0].abs().item() > 1  # off the image: samples zeros
    assert checked > 20


def test_rcf_free_ignores_the_calibration_and_the_baseline_does_not():
    torch.manual_seed(0)
    nominal_cfg, calib_cfg = DetectorConfig(), calibrated()
    frame = synthetic_frames(1, nominal_cfg)[0]
    noisy = perturbed_extrinsics([frame], 2.0, seed=0)[0]
    image = torch.from_numpy(frame["image"]).permute(2, 0, 1)[None].float() / 255
    raster = torch.rand(1, 3, nominal_cfg.encoder.size, nominal_cfg.encoder.size)
    with torch.no_grad():
        nominal = RCFFree(nominal_cfg).eval()
        a = nominal(image, raster, projections([frame]))["head"]
        assert torch.equal(a, nominal(image, raster, projections([noisy]))["head"])
        assert torch.equal(a, nominal(image, raster)["head"])
        baseline = RCFFree(calib_cfg).eval()
        c = baseline(image, raster, projections([frame]))["head"]
        assert not torch.allclose(c, baseline(image, raster, projections([noisy]))["head"])
        with pytest.raises(ValueError, match="needs the camera projection"):
            baseline(image, raster)


def test_committed_calibrated_baseline_loads_and_reads_its_calibration():
    from seafuse_fusion.detector.bench import CALIBRATED
    from seafuse_fusion.detector.infer import Detector, load_checkpoint

    model, cfg, meta = load_checkpoint(CALIBRATED)  # weights_only=True inside
    assert cfg.model.lift == "calibrated" and meta["steps"] == 9000
    frame = synthetic_frames(1, cfg)[0]
    noisy = perturbed_extrinsics([frame], 2.0, seed=0)[0]
    image = torch.from_numpy(frame["image"]).permute(2, 0, 1)[None].float() / 255
    raster = torch.rand(1, 3, cfg.encoder.size, cfg.encoder.size)
    with torch.no_grad():
        right = model(image, raster, projections([frame]))["head"]
        wrong = model(image, raster, projections([noisy]))["head"]
    assert torch.isfinite(right).all() and not torch.allclose(right, wrong)
    det = Detector(model, cfg)
    proj = camera_projection(frame["camera_k"], frame["ext_camera"])
    assert det.detect(frame["image"], frame["radar"], projection=proj).camera_only is False
    with pytest.raises(ValueError, match="needs the camera projection"):
        det.detect(frame["image"], frame["radar"])


def test_radar_only_network_and_pooled_cross_attention_shapes():
    from seafuse_fusion.detector.config import load_profile
    from seafuse_fusion.detector.losses import detection_loss

    cfg = load_profile("astyx")
    image = torch.rand(2, 3, cfg.model.image_height, cfg.model.image_width)
    raster = torch.rand(2, cfg.encoder.channels, cfg.encoder.size, cfg.encoder.size)
    head_channels = 1 + len(cfg.classes) + 8
    out = RCFFree(cfg)(image, raster)
    assert out["head"].shape == (2, head_channels, 64, 64) and out["bev_mask"].shape == (2, 2, 64, 64)
    radar_only = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, use_camera=False))
    net = RCFFree(radar_only)
    assert not hasattr(net, "backbone")
    out = net(image, raster)
    assert set(out) == {"head"} and out["head"].shape == (2, head_channels, 64, 64)
    batch = {"index": torch.full((2, 64, 64), -1), "boxes": torch.zeros(2, 4, 8)}
    batch["index"][0, 10, 20] = 0
    batch["boxes"][0, 0] = torch.tensor([67.0, 14.0, 0.5, 4.4, 1.8, 1.5, 0.0, 0.0])
    losses = detection_loss(out, batch, radar_only)
    assert set(losses) == {"total", "box", "cls", "obj"} and torch.isfinite(losses["total"])
