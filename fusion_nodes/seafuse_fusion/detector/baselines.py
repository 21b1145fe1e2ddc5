"""Baselines run in the same benchmark: radar-only clustering and calibration-dependent late fusion.

- `RadarClusterBaseline`: DBSCAN on the radar points (base_link, via the radar extrinsic), an
  oriented minimum-area box per cluster grown to class size priors, class from size / height.
- `CarClusterBaseline`: the same for a one-class automotive rig (Astyx): every cluster of car-like
  extent becomes a car box.
- `ProjectionLateFusion`: the same clusters, projected into the image with the camera and radar
  extrinsics; a cluster is kept and scored by the image foreground (pixels that differ from the
  row-median water/sky colour) under its projected points. With wrong extrinsics the projected
  points miss the objects, which is what the calibration-noise table measures.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from seafuse_fusion.detector.types import Boxes


def dbscan(xy: np.ndarray, eps: float, min_samples: int) -> np.ndarray:
    """[N] cluster label per point (-1 noise), plain DBSCAN on [N x 2]."""
    labels = np.full(len(xy), -1, np.int64)
    if not len(xy):
        return labels
    tree = cKDTree(xy)
    neigh = tree.query_ball_point(xy, eps)
    core = np.array([len(n) >= min_samples for n in neigh])
    cluster = 0
    for i in np.nonzero(core)[0]:
        if labels[i] >= 0:
            continue
        labels[i], stack = cluster, [i]
        while stack:
            j = stack.pop()
            if not core[j]:
                continue
            for q in neigh[j]:
                if labels[q] < 0:
                    labels[q] = cluster
                    stack.append(q)
        cluster += 1
    return labels


def to_base(points: np.ndarray, ext_radar: np.ndarray) -> np.ndarray:
    """Radar-frame [N x 5] -> base_link xyz [N x 3] with the base_link -> radar extrinsic."""
    return points[:, :3] @ ext_radar[:3, :3].T + ext_radar[:3, 3]


@dataclass
class RadarClusterBaseline:
    """DBSCAN + oriented box fit on radar points."""

    eps: float = 2.0
    """DBSCAN neighbourhood radius, metres."""
    min_samples: int = 2
    """DBSCAN core point neighbours (including itself)."""
    boat_length: float = 3.0
    """Clusters longer than this are boats."""
    buoy_height: float = 0.3
    """Non-boat clusters reaching higher than this above the water are buoys, else debris."""
    priors: tuple = ((8.0, 3.0, 2.5), (1.0, 1.0, 1.6), (0.8, 0.6, 0.3))
    """(l, w, h) minimum size per class (boat, buoy, debris): radar sees only the near side."""

    def clusters(self, points: np.ndarray, ext_radar: np.ndarray) -> list[np.ndarray]:
        """Index arrays of the clusters of finite points above the water clutter band."""
        ok = np.isfinite(points).all(axis=1)
        xyz = to_base(points, ext_radar)
        keep = np.nonzero(ok & (xyz[:, 2] > -0.5))[0]
        labels = dbscan(xyz[keep, :2], self.eps, self.min_samples)
        return [keep[labels == c] for c in range(labels.max() + 1)] if len(labels) else []

    def fit(self, xyz: np.ndarray) -> tuple[np.ndarray, int]:
        """One cluster [n x 3] -> ((x, y, z, l, w, h, yaw), class_id)."""
        (cx, cy), (a, b), ang = cv2.minAreaRect(xyz[:, :2].astype(np.float32))
        length, width, yaw = (a, b, np.radians(ang)) if a >= b else (b, a, np.radians(ang + 90))
        height = xyz[:, 2].max()
        cls = 0 if length > self.boat_length else (1 if height > self.buoy_height else 2)
        pl, pw, ph = self.priors[cls]
        length, width = max(length, pl), max(width, pw)
        # The visible returns lie on the near face: push the centre away from the sensor by half the growth.
        centre = np.array([cx, cy])
        direction = centre / max(np.linalg.norm(centre), 1e-6)
        centre = centre + direction * max(0.0, pw - b) / 2 if cls == 0 else centre
        return np.array([centre[0], centre[1], ph / 2 - 0.3, length, width, ph, yaw]), cls

    def detect(self, points: np.ndarray, ext_radar: np.ndarray) -> Boxes:
        xyz = to_base(points, ext_radar)
        rows, classes, scores = [], [], []
        for idx in self.clusters(points, ext_radar):
            box, cls = self.fit(xyz[idx])
            rows.append(box)
            classes.append(cls)
            scores.append(1.0 - np.exp(-len(idx) / 3.0))
        return boxes_from_rows(rows, classes, scores)


@dataclass
class CarClusterBaseline:
    """DBSCAN + oriented box fit on the radar points of an automotive rig: clusters no larger than a car
    are cars (class 0), the box grown to the car prior and pushed away from the sensor (the returns
    come from the near faces)."""

    eps: float = 1.5
    """DBSCAN neighbourhood radius, metres (chosen on Astyx frames 200-239 among 0.8 / 1.0 / 1.2 / 1.5)."""
    min_samples: int = 4
    """DBSCAN core point neighbours (including itself)."""
    prior: tuple[float, float, float] = (4.4, 1.8, 1.5)
    """(l, w, h) of the car box, metres."""
    max_extent: tuple[float, float] = (7.0, 3.5)
    """Clusters longer or wider than this (walls, rails, vegetation) are no car, metres."""
    straight_below: float = 2.5
    """A cluster shorter than this has no usable orientation: the box gets yaw 0 (along the road), metres."""

    def detect(self, points: np.ndarray, ext_radar: np.ndarray) -> Boxes:
        xyz = to_base(points, ext_radar)
        ok = np.nonzero(np.isfinite(xyz).all(axis=1))[0]
        labels = dbscan(xyz[ok, :2], self.eps, self.min_samples)
        rows, scores = [], []
        for c in range(labels.max() + 1 if len(labels) else 0):
            cluster = xyz[ok[labels == c]]
            (cx, cy), (a, b), ang = cv2.minAreaRect(cluster[:, :2].astype(np.float32))
            length, width, yaw = (a, b, np.radians(ang)) if a >= b else (b, a, np.radians(ang + 90))
            if length > self.max_extent[0] or width > self.max_extent[1]:
                continue
            if length < self.straight_below:
                yaw = 0.0
            pl, pw, ph = self.prior
            sight = np.array([cx, cy]) / max(np.hypot(cx, cy), 1e-6)
            axis = np.array([np.cos(yaw), np.sin(yaw)])
            # Extent of the grown box along the line of sight minus what the returns cover there.
            along = abs(sight @ axis) * pl + abs(sight[0] * axis[1] - sight[1] * axis[0]) * pw
            seen = np.ptp(cluster[:, :2] @ sight)
            centre = np.array([cx, cy]) + sight * max(0.0, along - seen) / 2
            rows.append([centre[0], centre[1], float(np.median(cluster[:, 2])), pl, pw, ph, yaw])
            scores.append(1.0 - np.exp(-len(cluster) / 8.0))
        return boxes_from_rows(rows, [0] * len(rows), scores)


def boxes_from_rows(rows: list, classes: list, scores: list) -> Boxes:
    arr = np.asarray(rows, np.float32).reshape(-1, 7)
    return Boxes(arr[:, 0:3], arr[:, 3:6], arr[:, 6], np.asarray(classes, np.int64), np.asarray(scores, np.float32),
                 np.zeros((len(arr), 3), np.float32))  # fmt: skip


def foreground(image: np.ndarray, threshold: float = 18.0) -> np.ndarray:
    """[H x W] float in [0, 1]: pixels that differ from their row's median colour (objects on water/sky)."""
    img = image.astype(np.float32)
    diff = np.abs(img - np.median(img, axis=1, keepdims=True)).sum(-1)
    fg = (diff > threshold).astype(np.float32)
    return cv2.dilate(fg, np.ones((3, 3), np.uint8))


@dataclass
class ProjectionLateFusion:
    """Radar clusters verified in the image through the extrinsics (calibration-dependent)."""

    radar: RadarClusterBaseline
    min_support: float = 0.3
    """Minimum fraction of a cluster's projected points that land on image foreground."""

    def detect(self, points: np.ndarray, image: np.ndarray, camera_k: np.ndarray, ext_camera: np.ndarray,
               ext_radar: np.ndarray) -> Boxes:  # fmt: skip
        fg = foreground(image)
        h, w = fg.shape
        xyz = to_base(points, ext_radar)
        cam = (xyz - ext_camera[:3, 3]) @ ext_camera[:3, :3]  # base_link -> camera_optical
        rows, classes, scores = [], [], []
        for idx in self.radar.clusters(points, ext_radar):
            pc = cam[idx]
            front = pc[:, 2] > 0.5
            if not front.any():
                continue
            uvw = pc[front] @ camera_k.T
            u, v = (uvw[:, 0] / uvw[:, 2]).round().astype(int), (uvw[:, 1] / uvw[:, 2]).round().astype(int)
            inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
            support = fg[v[inside], u[inside]].sum() / len(idx)
            if support < self.min_support:
                continue
            box, cls = self.radar.fit(xyz[idx])
            rows.append(box)
            classes.append(cls)
            scores.append(float(support) * (1.0 - np.exp(-len(idx) / 3.0)))
        return boxes_from_rows(rows, classes, scores)
