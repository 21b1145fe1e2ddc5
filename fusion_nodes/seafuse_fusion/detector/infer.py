"""Inference: preprocessing, decoding + rotated NMS, and the `Detector` (checkpoint -> boxes)."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from seafuse_common.config import flatten as flatten_config
from seafuse_common.config import from_flat
from seafuse_fusion.detector.bev_point import encode
from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.geometry import fuse_boxes, rotated_nms
from seafuse_fusion.detector.model import RCFFree, decode, fold_batchnorm
from seafuse_fusion.detector.refine import refine_centers_with_radar
from seafuse_fusion.detector.types import Boxes, Detections

DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "rcf_free.pt"
ASTYX_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "astyx_cc-by-nc-sa-4.0" / "rcf_free_astyx.pt"
"""Trained on Astyx HiRes2019 frames 0-239: CC BY-NC-SA 4.0 like its data (research and evaluation only)."""


def prepare_image(rgb: np.ndarray, cfg: DetectorConfig) -> np.ndarray:
    """[H x W x 3] uint8 -> [H' x W' x 3] uint8 at the network resolution."""
    size = (cfg.model.image_width, cfg.model.image_height)
    if rgb.shape[1::-1] == size:
        return np.ascontiguousarray(rgb)
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)


def to_tensors(images: np.ndarray, rasters: np.ndarray | None) -> tuple[torch.Tensor, torch.Tensor | None]:
    """[B x H x W x 3] uint8 and [B x 3 x S x S] float -> network inputs."""
    img = torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).float() / 255.0
    ras = None if rasters is None else torch.from_numpy(np.asarray(rasters, np.float32))
    return img, ras


def postprocess(head: torch.Tensor, cfg: DetectorConfig, *, score_threshold: float | None = None,
                radar_points: list[np.ndarray] | None = None) -> list[Boxes]:  # fmt: skip
    """Raw head [B x ch x Gx x Gy] -> one Boxes per frame (score threshold, rotated NMS per class).

    radar_points: B arrays [P x 5] in the radar frame; given, the boxes of `post.radar_refine_classes`
    get their centres refined on them, or a lower score without a strong return in reach (refine.py).
    """
    thr = cfg.post.score_threshold if score_threshold is None else score_threshold
    dec = {k: v.detach().cpu().numpy() for k, v in decode(head, cfg).items()}
    out = []
    for b in range(head.shape[0]):
        cls = dec["cls"][b].argmax(-1)
        score = dec["obj"][b] * dec["cls"][b].max(-1)
        keep = np.nonzero(score >= thr)[0]
        keep = keep[np.argsort(-score[keep])][: 4 * cfg.post.max_boxes]
        kept, fused = [], []
        for c in np.unique(cls[keep]):
            idx = keep[cls[keep] == c]
            chosen = rotated_nms(dec["boxes"][b, idx], score[idx], cfg.post.nms_iou)
            kept.append(idx[chosen])
            if cfg.post.fuse_iou > 0:
                fused.append(fuse_boxes(dec["boxes"][b, idx], score[idx], chosen, cfg.post.fuse_iou))
            else:
                fused.append(dec["boxes"][b, idx[chosen]])
        sel = np.concatenate(kept) if kept else np.zeros(0, np.int64)
        all_boxes = np.concatenate(fused) if fused else np.zeros((0, 5))
        order = np.argsort(-score[sel])[: cfg.post.max_boxes]
        sel, bx = sel[order], all_boxes[order]
        boxes = Boxes(
            centers=np.stack([bx[:, 0], bx[:, 1], dec["z"][b, sel]], 1).astype(np.float32),
            sizes=np.stack([bx[:, 2], bx[:, 3], dec["h"][b, sel]], 1).astype(np.float32),
            yaw=bx[:, 4].astype(np.float32),
            class_id=cls[sel].astype(np.int64),
            score=score[sel].astype(np.float32),
            velocity=np.zeros((len(sel), 3), np.float32),
        )
        if radar_points is not None:
            boxes = refine_centers_with_radar(boxes, radar_points[b], cfg.post, cfg.classes)
            # The refinement may lower scores: the threshold and the score order still hold after it.
            ranked = np.argsort(-boxes.score, kind="stable")
            boxes = boxes.select(ranked[boxes.score[ranked] >= thr])
        out.append(boxes)
    return out


def resolve_checkpoint(path: str | Path) -> Path:
    """A checkpoint parameter -> its file: empty = DEFAULT_CHECKPOINT; a relative path that does not exist
    from the working directory is taken relative to the shipped checkpoints folder."""
    if not str(path):
        return DEFAULT_CHECKPOINT
    path = Path(path)
    return DEFAULT_CHECKPOINT.parent / path if not path.is_absolute() and not path.exists() else path


def default_checkpoint(source: str | Path, *, astyx: bool = False) -> Path:
    """The checkpoint for a data source: ASTYX_CHECKPOINT for Astyx data (astyx=True, or a bag whose
    sensors.yaml names `source: astyx_hires2019`), else the shipped simulator checkpoint."""
    sensors = Path(source) / "sensors.yaml"
    if not astyx and sensors.is_file():
        import yaml

        astyx = (yaml.safe_load(sensors.read_text()) or {}).get("source") == "astyx_hires2019"
    return ASTYX_CHECKPOINT if astyx else DEFAULT_CHECKPOINT


def save_checkpoint(path: str | Path, model: RCFFree, cfg: DetectorConfig, **meta) -> None:
    """torch.save of {'state_dict', 'config' (flat dict), 'meta'}."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    torch.save({"state_dict": model.state_dict(), "config": flatten_config(cfg), "meta": meta}, path)


def load_checkpoint(path: str | Path) -> tuple[RCFFree, DetectorConfig, dict]:
    """Load with weights_only=True; returns the model in eval mode, its config and metadata."""
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    flat = {k: tuple(v) if isinstance(v, list) else v for k, v in ckpt["config"].items()}
    cfg = from_flat(DetectorConfig, flat)
    model = RCFFree(cfg)
    model.load_state_dict(ckpt["state_dict"])
    return model.eval(), cfg, ckpt.get("meta", {})


class Detector:
    """numpy in, Detections out: `Detector.from_checkpoint(path).detect(rgb, radar_points)`."""

    def __init__(self, model: RCFFree, cfg: DetectorConfig) -> None:
        self.model = fold_batchnorm(model)  # inference only: the caller's model is left as it is
        self.cfg = cfg

    @classmethod
    def from_checkpoint(cls, path: str | Path = DEFAULT_CHECKPOINT, *, post: dict | None = None) -> Detector:
        model, cfg, _ = load_checkpoint(path)
        if post:
            cfg = dataclasses.replace(cfg, post=dataclasses.replace(cfg.post, **post))
        return cls(model, cfg)

    @torch.no_grad()
    def detect(self, rgb: np.ndarray, radar_points: np.ndarray | None, *, keep_raster: bool = False,
               projection: np.ndarray | None = None, timings: dict[str, float] | None = None) -> Detections:  # fmt: skip
        """rgb [H x W x 3] uint8; radar_points [N x 5] (x, y, z, doppler, rcs) in the radar frame or None;
        projection [3 x 4] base_link -> network-input pixels, needed only by a calibrated-lift baseline;
        timings, given, receives the seconds of 'inputs' (resize, radar encoding), 'network' and 'boxes'
        (decoding, NMS)."""
        t0 = time.perf_counter()
        camera_only = radar_points is None or len(radar_points) == 0
        pts = np.zeros((0, 5)) if camera_only else radar_points
        raster = encode(pts, self.cfg.encoder)
        img, ras = to_tensors(prepare_image(rgb, self.cfg)[None], raster[None])
        proj = None if projection is None else torch.from_numpy(np.asarray(projection, np.float32))[None]
        t1 = time.perf_counter()
        head = self.model(img, ras if self.model.radar is not None else None, proj)["head"]
        t2 = time.perf_counter()
        boxes = postprocess(head, self.cfg, radar_points=None if camera_only or self.model.radar is None else [pts])[0]
        if timings is not None:
            timings.update(inputs=t1 - t0, network=t2 - t1, boxes=time.perf_counter() - t2)
        return Detections(
            boxes=boxes, camera_only=camera_only, bev_raster=raster.transpose(1, 2, 0) if keep_raster else None
        )
