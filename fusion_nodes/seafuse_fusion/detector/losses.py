"""Targets and losses: L = L_box (CIoU) + L_cls (BCE) + L_obj (BCE), weights 1/1/1 (Sec. 3.4),
plus the FV/BEV mask supervision of the view-decoupling MLPs (cross-entropy, `mask_weight`).

The objectness target of a positive cell is the (detached) IoU of its own decoded box with its
target, as in the YOLO family the paper's head follows: with a hard 1 the best-scored cell of a boat
was often a poorly localised interior cell, and NMS then removed the well-placed one.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812 (PyTorch convention)

from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.model import decode


def assign_targets(boxes: np.ndarray, cfg: DetectorConfig, *, interior: float = 0.6) -> tuple[np.ndarray, np.ndarray]:
    """Cell assignment: boxes [M x 8] (x, y, z, l, w, h, yaw, class).

    Positive cells are the centre cell of every box plus the cells whose centre lies inside the box
    shrunk to `interior` of its size (more supervision for boats; NMS removes the duplicates).
    Returns index [Gx x Gy] (box index per positive cell, -1 elsewhere) and the boxes. Centre cells
    always belong to their own box; elsewhere the smaller box wins.
    """
    g = cfg.grid
    index = np.full((g.cells_x, g.cells_y), -1, np.int64)
    rows = np.floor((g.x_max - boxes[:, 0]) / g.cell).astype(np.int64)
    cols = np.floor((g.y_half - boxes[:, 1]) / g.cell).astype(np.int64)
    inside = (rows >= 0) & (rows < g.cells_x) & (cols >= 0) & (cols < g.cells_y)
    order = np.argsort(-(boxes[:, 3] * boxes[:, 4]), kind="stable")  # large first, smaller overwrite
    if interior > 0:
        xs = g.x_max - (np.arange(g.cells_x) + 0.5) * g.cell
        ys = g.y_half - (np.arange(g.cells_y) + 0.5) * g.cell
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        for i in order:
            b = boxes[i]
            c, s = np.cos(b[6]), np.sin(b[6])
            u, v = c * (gx - b[0]) + s * (gy - b[1]), -s * (gx - b[0]) + c * (gy - b[1])
            index[(np.abs(u) <= interior * b[3] / 2) & (np.abs(v) <= interior * b[4] / 2)] = i
    for i in order:
        if inside[i]:
            index[rows[i], cols[i]] = i
    return index, boxes


def ciou_loss(pred: torch.Tensor, target: torch.Tensor, eps: float = 1e-7) -> torch.Tensor:
    """1 - CIoU of axis-aligned boxes [N x 4] (cx, cy, l, w) -> [N].

    Called in the target box frame (prediction rotated into it), so the orientation error is
    left to the separate yaw term.
    """
    p1, p2 = pred[:, :2] - pred[:, 2:] / 2, pred[:, :2] + pred[:, 2:] / 2
    t1, t2 = target[:, :2] - target[:, 2:] / 2, target[:, :2] + target[:, 2:] / 2
    wh = (torch.min(p2, t2) - torch.max(p1, t1)).clamp(min=0)
    inter = wh[:, 0] * wh[:, 1]
    union = pred[:, 2] * pred[:, 3] + target[:, 2] * target[:, 3] - inter + eps
    iou = inter / union
    enclose = torch.max(p2, t2) - torch.min(p1, t1)
    c2 = (enclose**2).sum(1) + eps
    rho2 = ((pred[:, :2] - target[:, :2]) ** 2).sum(1)
    v = (4 / math.pi**2) * (
        torch.atan(target[:, 2] / (target[:, 3] + eps)) - torch.atan(pred[:, 2] / (pred[:, 3] + eps))
    ) ** 2
    with torch.no_grad():
        alpha = v / (1 - iou + v + eps)
    return 1 - (iou - rho2 / c2 - alpha * v)


def yaw_symmetry(target: torch.Tensor) -> torch.Tensor:
    """[N x 8] targets -> [N] angle multiplier: 2 for rectangles (yaw + pi is the same box), 4 for squares.

    A square footprint (the cylindrical buoys) is the same box every pi/2, and its labelled yaw is
    arbitrary: comparing quadrupled angles stops the yaw term from asking for the unobservable.
    """
    square = (target[:, 3] - target[:, 4]).abs() <= 0.05 * target[:, 3:5].max(1).values
    return torch.where(square, 4.0, 2.0)


def box_quality(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """IoU-like localisation quality in [0, 1] of pred [N x 5] (x, y, l, w, yaw) against target [N x 8] -> [N].

    IoU of the two footprints in the target's frame (axis-aligned there) times (1 + cos(m dyaw)) / 2
    with m from `yaw_symmetry` (cos^2 of the yaw error for rectangles): a cheap stand-in for the
    rotated IoU that falls with the orientation error and agrees with it at zero.
    """
    yaw_t = target[:, 6]
    c, s = torch.cos(yaw_t), torch.sin(yaw_t)
    d = pred[:, :2] - target[:, :2]
    u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    overlap_l = torch.min(u + pred[:, 2] / 2, target[:, 3] / 2) - torch.max(u - pred[:, 2] / 2, -target[:, 3] / 2)
    overlap_w = torch.min(v + pred[:, 3] / 2, target[:, 4] / 2) - torch.max(v - pred[:, 3] / 2, -target[:, 4] / 2)
    inter = overlap_l.clamp(min=0) * overlap_w.clamp(min=0)
    union = pred[:, 2] * pred[:, 3] + target[:, 3] * target[:, 4] - inter
    orientation = 0.5 * (1 + torch.cos(yaw_symmetry(target) * (pred[:, 4] - yaw_t)))
    return (inter / union.clamp(min=1e-9)) * orientation


def box_loss(pred: torch.Tensor, z: torch.Tensor, h: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """pred [N x 5] (x, y, l, w, yaw), z/h [N], target [N x 8] -> mean box loss (CIoU + yaw + z/h)."""
    yaw_t = target[:, 6]
    c, s = torch.cos(yaw_t), torch.sin(yaw_t)
    d = pred[:, :2] - target[:, :2]
    local = torch.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], 1)
    zeros = torch.zeros_like(local)
    ciou = ciou_loss(torch.cat([local, pred[:, 2:4]], 1), torch.cat([zeros, target[:, 3:5]], 1))
    # Box IoU is invariant to yaw + pi (+ pi/2 for squares): compare doubled (quadrupled) angles.
    yaw = 1 - torch.cos(yaw_symmetry(target) * (pred[:, 4] - yaw_t))
    zh = (z - target[:, 2]).abs() + (torch.log(h) - torch.log(target[:, 5].clamp(min=1e-3))).abs()
    return (ciou + yaw + 0.5 * zh).mean()


def detection_loss(out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor], cfg: DetectorConfig,
                   *, mask_weight: float = 1.0, objectness: str = "balanced") -> dict[str, torch.Tensor]:  # fmt: skip
    """Loss terms of one batch.

    batch: index [B x Gx x Gy] (target box per cell or -1), boxes [B x M x 8] (padded),
    fv_label [B x Zf x Wf], bev_label [B x Gx x Gy] (0 = background, class + 1).
    """
    k = len(cfg.classes)
    dec = decode(out["head"], cfg)
    index = batch["index"].flatten(1)  # [B x G]
    pos = index >= 0
    raw_obj = out["head"].flatten(2)[:, 0]
    is_pos = pos.float()
    obj_t = torch.zeros_like(raw_obj)
    zero = raw_obj.sum() * 0
    l_box, l_cls = zero, zero
    if pos.any():
        b_idx, g_idx = torch.nonzero(pos, as_tuple=True)
        tgt = batch["boxes"][b_idx, index[b_idx, g_idx]]  # [P x 8]
        pred = dec["boxes"][b_idx, g_idx]
        l_box = box_loss(pred, dec["z"][b_idx, g_idx], dec["h"][b_idx, g_idx], tgt)
        raw_cls = out["head"].flatten(2).transpose(1, 2)[b_idx, g_idx, 1 : 1 + k]
        l_cls = F.binary_cross_entropy_with_logits(raw_cls, F.one_hot(tgt[:, 7].long(), k).float())
        obj_t[b_idx, g_idx] = box_quality(pred.detach(), tgt).clamp(0.0, 1.0)
    bce = F.binary_cross_entropy_with_logits(raw_obj, obj_t, reduction="none")
    if objectness == "quality_focal":
        # Quality focal loss (GFL, Li et al. 2020): BCE against the soft IoU target, each cell weighted by
        # its squared error, summed over all cells and divided by the positives.
        l_obj = (bce * (torch.sigmoid(raw_obj) - obj_t).pow(2)).sum() / is_pos.sum().clamp(min=1)
    else:
        # Balanced BCE: positives and negatives averaged separately (a few objects in ~1000 cells).
        l_obj_pos = (bce * is_pos).sum() / is_pos.sum().clamp(min=1)
        l_obj_neg = (bce * (1 - is_pos)).sum() / (1 - is_pos).sum().clamp(min=1)
        l_obj = l_obj_pos + l_obj_neg
    losses = {"box": l_box, "cls": l_cls, "obj": l_obj}
    if "fv_mask" in out:  # the image branch's view-decoupling supervision (absent in a radar-only network)
        losses["fv_mask"] = F.cross_entropy(out["fv_mask"], batch["fv_label"])
        losses["bev_mask"] = F.cross_entropy(out["bev_mask"], batch["bev_label"])
    total = l_box + l_cls + l_obj + mask_weight * (losses.get("fv_mask", zero) + losses.get("bev_mask", zero))
    return {"total": total, **losses}
