"""Rotated ground-plane boxes: corners, exact polygon IoU, rotated NMS, BEV rasterisation.

A BEV box is (x, y, l, w, yaw): centre, length along the heading, width, heading about +z.
IoU is exact (convex polygon clipping, Sutherland-Hodgman), not an axis-aligned approximation.
"""

from __future__ import annotations

import numpy as np


def corners(boxes: np.ndarray) -> np.ndarray:
    """[N x 5] (x, y, l, w, yaw) -> [N x 4 x 2] corners, counter-clockwise."""
    boxes = np.asarray(boxes, np.float64).reshape(-1, 5)
    c, s = np.cos(boxes[:, 4]), np.sin(boxes[:, 4])
    hl, hw = boxes[:, 2] / 2, boxes[:, 3] / 2
    local = np.stack([np.stack([hl, hw], -1), np.stack([-hl, hw], -1), np.stack([-hl, -hw], -1),
                      np.stack([hl, -hw], -1)], axis=1)  # fmt: skip
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], axis=1)  # [N x 2 x 2]
    return np.einsum("nij,nkj->nki", rot, local) + boxes[:, None, :2]


def _clip(subject: list, a: np.ndarray, b: np.ndarray) -> list:
    """Keep the part of polygon `subject` left of the directed edge a -> b."""
    out = []
    if not subject:
        return out
    edge = b - a

    def side(p):
        return edge[0] * (p[1] - a[1]) - edge[1] * (p[0] - a[0])

    prev = subject[-1]
    for cur in subject:
        sc, sp = side(cur), side(prev)
        if sc >= 0:
            if sp < 0:
                out.append(prev + (cur - prev) * (sp / (sp - sc)))
            out.append(cur)
        elif sp >= 0:
            out.append(prev + (cur - prev) * (sp / (sp - sc)))
        prev = cur
    return out


def polygon_area(poly) -> float:
    if len(poly) < 3:
        return 0.0
    p = np.asarray(poly)
    return 0.5 * abs(float(np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(p[:, 1], np.roll(p[:, 0], -1))))


def intersection_area(ca: np.ndarray, cb: np.ndarray) -> float:
    """Area of the intersection of two convex CCW quadrilaterals [4 x 2]."""
    poly = list(ca)
    for i in range(4):
        poly = _clip(poly, cb[i], cb[(i + 1) % 4])
    return polygon_area(poly)


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[N x M] rotated BEV IoU between [N x 5] and [M x 5] boxes."""
    a, b = np.asarray(a, np.float64).reshape(-1, 5), np.asarray(b, np.float64).reshape(-1, 5)
    out = np.zeros((len(a), len(b)))
    if not len(a) or not len(b):
        return out
    ca, cb = corners(a), corners(b)
    area_a, area_b = a[:, 2] * a[:, 3], b[:, 2] * b[:, 3]
    ra, rb = np.hypot(a[:, 2], a[:, 3]) / 2, np.hypot(b[:, 2], b[:, 3]) / 2
    dist = np.linalg.norm(a[:, None, :2] - b[None, :, :2], axis=-1)
    for i, j in zip(*np.nonzero(dist < ra[:, None] + rb[None, :])):  # only pairs whose circles touch
        inter = intersection_area(ca[i], cb[j])
        union = area_a[i] + area_b[j] - inter
        out[i, j] = inter / union if union > 0 else 0.0
    return out


def iou_matrix_3d(a: np.ndarray, b: np.ndarray, za: np.ndarray, zb: np.ndarray) -> np.ndarray:
    """[N x M] IoU of the volumes of boxes with footprints a [N x 5], b [M x 5] (x, y, l, w, yaw) and vertical
    extents za [N x 2], zb [M x 2] (centre z, height), metres; the boxes stand upright (roll = pitch = 0)."""
    a, b = np.asarray(a, np.float64).reshape(-1, 5), np.asarray(b, np.float64).reshape(-1, 5)
    za, zb = np.asarray(za, np.float64).reshape(-1, 2), np.asarray(zb, np.float64).reshape(-1, 2)
    iou = iou_matrix(a, b)
    area_a, area_b = a[:, 2] * a[:, 3], b[:, 2] * b[:, 3]
    inter_bev = iou * (area_a[:, None] + area_b[None, :]) / (1 + iou)  # from IoU = I / (A + B - I)
    top = np.minimum((za[:, 0] + za[:, 1] / 2)[:, None], (zb[:, 0] + zb[:, 1] / 2)[None, :])
    bottom = np.maximum((za[:, 0] - za[:, 1] / 2)[:, None], (zb[:, 0] - zb[:, 1] / 2)[None, :])
    inter = inter_bev * np.clip(top - bottom, 0, None)
    union = (area_a * za[:, 1])[:, None] + (area_b * zb[:, 1])[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def rotated_nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float, *, max_keep: int = 1000) -> np.ndarray:
    """Indices of boxes kept by greedy rotated NMS, by descending score.

    IoUs are computed lazily (each kept box against the boxes still alive), not as a full matrix.
    """
    order = np.argsort(-np.asarray(scores), kind="stable")
    boxes = np.asarray(boxes, np.float64).reshape(-1, 5)[order]
    alive = np.ones(len(order), bool)
    keep: list[int] = []
    for k in range(len(order)):
        if not alive[k]:
            continue
        keep.append(int(order[k]))
        if len(keep) >= max_keep:
            break
        rest = np.nonzero(alive[k + 1 :])[0] + k + 1
        if len(rest):
            alive[rest[iou_matrix(boxes[k : k + 1], boxes[rest])[0] > iou_threshold]] = False
    return np.asarray(keep, np.int64)


def fuse_boxes(boxes: np.ndarray, scores: np.ndarray, keep: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Score-weighted fusion (weighted NMS): each kept box [5] becomes the mean of the boxes [N x 5] that
    overlap it by >= iou_threshold (itself included), weighted by score; yaw by the circular mean of
    the doubled angle (a box is the same at yaw + pi). Returns [K x 5] for the K kept indices.

    The cells around an object each regress a box; the best-scored one is not always the best placed,
    and the average of the overlapping ones is better than either on its own.
    """
    boxes = np.asarray(boxes, np.float64).reshape(-1, 5)
    scores = np.asarray(scores, np.float64)
    out = boxes[keep].copy()
    for n, k in enumerate(keep):
        member = iou_matrix(boxes[k : k + 1], boxes)[0] >= iou_threshold
        member[k] = True
        w = scores[member]
        out[n, :4] = (w[:, None] * boxes[member, :4]).sum(0) / w.sum()
        two = 2 * boxes[member, 4]
        out[n, 4] = 0.5 * np.arctan2((w * np.sin(two)).sum(), (w * np.cos(two)).sum())
    return out


def rasterize_boxes(boxes: np.ndarray, labels: np.ndarray, *, x_max: float, y_half: float, rows: int, cols: int,
                    fill: int = 0) -> np.ndarray:  # fmt: skip
    """[rows x cols] int map: label+1 of the box covering each cell centre (fill where none).

    Grid convention of the detector: row i at x = x_max - (i + 0.5) cell, col j at
    y = y_half - (j + 0.5) cell (forward up, left on the left).
    """
    cell_x, cell_y = x_max / rows, 2 * y_half / cols
    xs = x_max - (np.arange(rows) + 0.5) * cell_x
    ys = y_half - (np.arange(cols) + 0.5) * cell_y
    out = np.full((rows, cols), fill, np.int64)
    for box, label in zip(np.asarray(boxes, np.float64).reshape(-1, 5), labels):
        # Enlarge tiny boxes to half a cell so that every object marks at least its own cell.
        hl, hw = max(box[2], cell_x) / 2, max(box[3], cell_y) / 2
        # Only the cells within the box's bounding circle can be inside it.
        reach = np.hypot(hl, hw)
        r0, r1 = np.searchsorted(-xs, [-(box[0] + reach), -(box[0] - reach)], side="left")
        c0, c1 = np.searchsorted(-ys, [-(box[1] + reach), -(box[1] - reach)], side="left")
        if r0 >= r1 or c0 >= c1:
            continue
        dx, dy = xs[r0:r1, None] - box[0], ys[None, c0:c1] - box[1]
        c, s = np.cos(box[4]), np.sin(box[4])
        u, v = c * dx + s * dy, -s * dx + c * dy
        window = out[r0:r1, c0:c1]
        window[(np.abs(u) <= hl) & (np.abs(v) <= hw)] = int(label) + 1
    return out
