"""Evaluation on cached frames: model / baselines, calibration noise, empty radar, latency."""

from __future__ import annotations

import time

import numpy as np
import torch

from seafuse_fusion.detector.augment import camera_projection, rotate_camera, rotation_noise
from seafuse_fusion.detector.baselines import ProjectionLateFusion, RadarClusterBaseline
from seafuse_fusion.detector.bev_point import encode
from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.dataset import gt_boxes
from seafuse_fusion.detector.infer import postprocess, to_tensors
from seafuse_fusion.detector.metrics import BevEvaluator
from seafuse_fusion.detector.model import RCFFree
from seafuse_fusion.detector.types import Boxes


def noise_rotations(count: int, sigma_deg: float, seed: int) -> list[np.ndarray]:
    """`count` [3 x 3] rotations with Gaussian roll/pitch/yaw noise of std sigma_deg, one per frame, seeded."""
    rng = np.random.default_rng(seed)
    return [rotation_noise(sigma_deg, rng) for _ in range(count)]


def perturbed_frames(frames: list[dict], sigma_deg: float, seed: int) -> list[dict]:
    """Frames whose real camera mounting is rotated by noise (the extrinsics stay nominal)."""
    if sigma_deg <= 0:
        return frames
    rotations = noise_rotations(len(frames), sigma_deg, seed)
    return [{**f, "image": rotate_camera(f["image"], f["camera_k"], rot)} for f, rot in zip(frames, rotations)]


def perturbed_extrinsics(frames: list[dict], sigma_deg: float, seed: int) -> list[dict]:
    """Frames whose camera extrinsic (the calibration a projection method uses) is rotated by noise in
    the camera frame; the image, the radar and the real mounting stay as they are (paper 003 Sec. 4.3.3)."""
    if sigma_deg <= 0:
        return frames
    out = []
    for f, rot in zip(frames, noise_rotations(len(frames), sigma_deg, seed)):
        ext = np.array(f["ext_camera"], dtype=np.float64, copy=True)
        ext[:3, :3] = ext[:3, :3] @ rot
        out.append({**f, "ext_camera": ext})
    return out


def projections(frames: list[dict]) -> torch.Tensor:
    """[B x 3 x 4] camera projections of the frames' calibration (read by the calibrated-lift baseline only)."""
    return torch.from_numpy(np.stack([camera_projection(f["camera_k"], f["ext_camera"]) for f in frames]))


DIFFICULTY = {"easy": 0, "moderate": 1, "hard": 2}
"""Highest published occlusion level scored at each difficulty (KITTI convention: harder objects are
ignored, not missed; every level includes the easier ones)."""


@torch.no_grad()
def predict(model: RCFFree, cfg: DetectorConfig, frames: list[dict], *, empty_radar: bool = False,
            batch_size: int = 16, rasters: list | None = None, score_threshold: float = 0.05) -> list[Boxes]:  # fmt: skip
    """Decoded boxes of the model on every frame (batched; radar refinement as the decoding says)."""
    model.eval()
    preds: list[Boxes] = []
    for start in range(0, len(frames), batch_size):
        chunk = frames[start : start + batch_size]
        if empty_radar:
            ras = np.stack([encode(np.zeros((0, 5)), cfg.encoder) for _ in chunk])
        elif rasters is not None:
            ras = np.stack(rasters[start : start + batch_size])
        else:
            ras = np.stack([encode(f["radar"], cfg.encoder) for f in chunk])
        img, ras_t = to_tensors(np.stack([f["image"] for f in chunk]), ras)
        head = model(img, ras_t if model.radar is not None else None, projections(chunk))["head"]
        points = None if empty_radar or model.radar is None else [f["radar"] for f in chunk]
        preds += postprocess(head, cfg, score_threshold=score_threshold, radar_points=points)
    return preds


def score(preds: list[Boxes], frames: list[dict], cfg: DetectorConfig, *, miou_score: float | None = None) -> dict:
    """mAP_BEV@0.5 / @0.25 and mIoU_BEV of per-frame predictions, percent. Frames of real data (with
    'ignore' and 'occlusion') also give AP_3D@0.5 per class and AP_BEV@0.5 per class and difficulty."""
    area = (cfg.classes, cfg.grid, cfg.model.nominal_hfov_deg)
    ev = BevEvaluator(*area, miou_score=cfg.post.score_threshold if miou_score is None else miou_score)
    ev25 = BevEvaluator(*area, iou_threshold=0.25)
    real = bool(frames) and "occlusion" in frames[0]
    ev3d = BevEvaluator(*area, volume=True)
    by_difficulty = {name: BevEvaluator(*area) for name in DIFFICULTY}
    for f, pred in zip(frames, preds):
        gt = gt_boxes(f["boxes"])
        ignore = gt_boxes(f["ignore"]) if real else None
        for evaluator in (ev, ev25, ev3d) if real else (ev, ev25):
            evaluator.add(pred, gt, ignore)
        if real:
            for name, level in DIFFICULTY.items():
                harder = np.asarray(f["occlusion"]) > level
                by_difficulty[name].add(pred, gt.select(~harder), Boxes.concat([ignore, gt.select(harder)]))
    res = ev.result()
    res["map_bev25"] = ev25.result()["map_bev50"]  # same AP, looser IoU 0.25 (localisation diagnostic)
    res["ap_bev50"] = res["ap_per_class"]
    if real:
        res["ap3d50"] = ev3d.result()["ap_per_class"]
        per = {name: e.result() for name, e in by_difficulty.items()}
        res["ap_bev50_by_difficulty"] = {c: {n: per[n]["ap_per_class"][c] for n in DIFFICULTY} for c in cfg.classes}
        res["gt_by_difficulty"] = {c: {n: per[n]["gt_per_class"][c] for n in DIFFICULTY} for c in cfg.classes}
    return res


def evaluate_model(model: RCFFree, cfg: DetectorConfig, frames: list[dict], *, empty_radar: bool = False,
                   batch_size: int = 16, rasters: list | None = None, score_threshold: float = 0.05) -> dict:  # fmt: skip
    """`score` of the model on frames; also ms_per_frame (batch 1 timing on the first 20)."""
    preds = predict(model, cfg, frames, empty_radar=empty_radar, batch_size=batch_size, rasters=rasters,
                    score_threshold=score_threshold)  # fmt: skip
    res = score(preds, frames, cfg)
    res["ms_per_frame"] = time_model(model, cfg, frames[:20], empty_radar=empty_radar)
    return res


@torch.no_grad()
def time_model(model: RCFFree, cfg: DetectorConfig, frames: list[dict], *, empty_radar: bool = False) -> float:
    """Median end-to-end ms per frame at batch 1: BEV-Point encoding + network + decoding/NMS."""
    times = []
    for f in frames:
        t0 = time.perf_counter()
        ras = encode(np.zeros((0, 5)) if empty_radar else f["radar"], cfg.encoder)
        img, ras_t = to_tensors(f["image"][None], ras[None])
        points = None if empty_radar or model.radar is None else [f["radar"]]
        head = model(img, ras_t if model.radar is not None else None, projections([f]))["head"]
        postprocess(head, cfg, radar_points=points)
        times.append(1000 * (time.perf_counter() - t0))
    return float(np.median(times)) if times else 0.0


def evaluate_baseline(name: str, cfg: DetectorConfig, frames: list[dict]) -> dict:
    """'radar_dbscan' or 'late_fusion_projection' on frames (using the frames' nominal extrinsics)."""
    radar = RadarClusterBaseline()
    late = ProjectionLateFusion(radar)
    preds, times = [], []
    for f in frames:
        t0 = time.perf_counter()
        if name == "radar_dbscan":
            preds.append(radar.detect(f["radar"], f["ext_radar"]))
        else:
            preds.append(late.detect(f["radar"], f["image"], f["camera_k"], f["ext_camera"], f["ext_radar"]))
        times.append(1000 * (time.perf_counter() - t0))
    res = score(preds, frames, cfg, miou_score=0.3)
    res["ms_per_frame"] = float(np.median(times)) if times else 0.0
    return res
