"""mAP_BEV@0.5 (rotated IoU on the ground plane), AP_3D (rotated IoU of the volumes), per-class AP and mIoU_BEV.

Ignored boxes (KITTI convention: other vehicle classes, objects harder than the evaluated difficulty)
count neither way: a detection matched to no scored box but overlapping an ignored one by the IoU
threshold is dropped instead of counted as a false positive.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from seafuse_fusion.detector.config import GridConfig
from seafuse_fusion.detector.geometry import iou_matrix, iou_matrix_3d, rasterize_boxes
from seafuse_fusion.detector.types import Boxes


def area_mask(centers: np.ndarray, grid: GridConfig, hfov_deg: float) -> np.ndarray:
    """[N] bool: which centres [N x >=2] (base_link) lie in the detection area, the BEV grid within the
    nominal camera FOV."""
    c = np.asarray(centers, np.float64)
    in_fov = np.abs(np.arctan2(c[:, 1], c[:, 0])) <= np.radians(hfov_deg) / 2
    return (c[:, 0] >= 0) & (c[:, 0] < grid.x_max) & (np.abs(c[:, 1]) < grid.y_half) & in_fov


def in_area(boxes: Boxes, grid: GridConfig, hfov_deg: float) -> Boxes:
    """The boxes whose centre lies in the detection area (`area_mask`)."""
    return boxes.select(area_mask(boxes.centers, grid, hfov_deg))


def average_precision(scores: np.ndarray, matched: np.ndarray, n_gt: int) -> float:
    """All-point interpolated AP (VOC 2010+) from detection scores and true-positive flags."""
    if n_gt == 0:
        return float("nan")
    if len(scores) == 0:
        return 0.0
    order = np.argsort(-scores, kind="stable")
    tp = matched[order].astype(np.float64)
    ctp, cfp = np.cumsum(tp), np.cumsum(1 - tp)
    recall, precision = ctp / n_gt, ctp / np.maximum(ctp + cfp, 1e-9)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[1.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    step = np.nonzero(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[step + 1] - mrec[step]) * mpre[step + 1]))


@dataclass
class BevEvaluator:
    """Accumulate frames with `add(pred, gt)`, then `result()`."""

    classes: tuple[str, ...]
    grid: GridConfig
    hfov_deg: float = 70.0
    """Nominal camera FOV bounding the evaluated area."""
    iou_threshold: float = 0.5
    volume: bool = False
    """True = AP_3D (IoU of the boxes' volumes), False = AP_BEV (IoU of the ground-plane footprints)."""
    miou_score: float = 0.3
    """Score above which predicted boxes count for mIoU_BEV."""
    miou_cell: float = 0.25
    """Raster cell of the mIoU_BEV occupancy maps, metres."""
    _dets: list = field(default_factory=list)
    _n_gt: np.ndarray | None = None
    _inter: np.ndarray | None = None
    _union: np.ndarray | None = None
    frames: int = 0

    def __post_init__(self) -> None:
        k = len(self.classes)
        self._n_gt, self._inter, self._union = np.zeros(k, np.int64), np.zeros(k), np.zeros(k)

    def add(self, pred: Boxes, gt: Boxes, ignore: Boxes | None = None) -> None:
        """One frame: predictions, scored ground truth and ignored boxes (class_id -1 = ignored for every class)."""
        pred, gt = in_area(pred, self.grid, self.hfov_deg), in_area(gt, self.grid, self.hfov_deg)
        self.frames += 1
        for c in range(len(self.classes)):
            p, g = pred.select(pred.class_id == c), gt.select(gt.class_id == c)
            self._n_gt[c] += len(g)
            matched = self._match(p, g)
            keep = np.ones(len(p), bool)
            if ignore is not None and len(ignore) and (~matched).any():
                dont_care = ignore.select((ignore.class_id == c) | (ignore.class_id < 0))
                keep = matched | ~(self._iou(p, dont_care) >= self.iou_threshold).any(axis=1)
            self._dets.append((c, p.score[keep].astype(np.float64), matched[keep]))
        self._add_occupancy(pred.select(pred.score >= self.miou_score), gt)

    def _iou(self, a: Boxes, b: Boxes) -> np.ndarray:
        if not self.volume:
            return iou_matrix(a.bev, b.bev)
        return iou_matrix_3d(a.bev, b.bev, np.c_[a.centers[:, 2], a.sizes[:, 2]], np.c_[b.centers[:, 2], b.sizes[:, 2]])

    def _match(self, p: Boxes, g: Boxes) -> np.ndarray:
        """[len(p)] bool: greedy matching by descending score, each ground-truth box taken once."""
        matched = np.zeros(len(p), bool)
        if len(p) and len(g):
            iou = self._iou(p, g)
            taken = np.zeros(len(g), bool)
            for i in np.argsort(-p.score, kind="stable"):
                j = int(np.argmax(np.where(taken, -1.0, iou[i])))
                if iou[i, j] >= self.iou_threshold and not taken[j]:
                    matched[i], taken[j] = True, True
        return matched

    def _add_occupancy(self, pred: Boxes, gt: Boxes) -> None:
        rows = round(self.grid.x_max / self.miou_cell)
        cols = round(2 * self.grid.y_half / self.miou_cell)
        kw = dict(x_max=self.grid.x_max, y_half=self.grid.y_half, rows=rows, cols=cols)
        p = rasterize_boxes(pred.bev, pred.class_id, **kw)
        g = rasterize_boxes(gt.bev, gt.class_id, **kw)
        for c in range(len(self.classes)):
            self._inter[c] += np.sum((p == c + 1) & (g == c + 1))
            self._union[c] += np.sum((p == c + 1) | (g == c + 1))

    def result(self) -> dict:
        """{'map_bev50', 'miou_bev' (percent), 'ap_per_class', 'iou_per_class', 'gt_per_class', 'frames'}."""
        ap = {}
        for c, name in enumerate(self.classes):
            parts = [(s, m) for cc, s, m in self._dets if cc == c]
            scores = np.concatenate([s for s, _ in parts]) if parts else np.zeros(0)
            matched = np.concatenate([m for _, m in parts]) if parts else np.zeros(0, bool)
            ap[name] = average_precision(scores, matched, int(self._n_gt[c]))
        valid = [v for v in ap.values() if np.isfinite(v)]
        ious = {
            n: float(self._inter[c] / self._union[c]) if self._union[c] else float("nan")
            for c, n in enumerate(self.classes)
        }
        valid_iou = [v for c, v in enumerate(ious.values()) if self._n_gt[c] > 0 and np.isfinite(v)]
        return {
            "map_bev50": 100.0 * float(np.mean(valid)) if valid else 0.0,
            "miou_bev": 100.0 * float(np.mean(valid_iou)) if valid_iou else 0.0,
            "ap_per_class": {k: 100.0 * v for k, v in ap.items()},
            "iou_per_class": {k: 100.0 * v for k, v in ious.items()},
            "gt_per_class": {n: int(self._n_gt[c]) for c, n in enumerate(self.classes)},
            "frames": self.frames,
        }
