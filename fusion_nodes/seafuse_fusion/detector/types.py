"""Plain dataclasses passed between the detector core, its baselines and the node."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Boxes:
    """N rotated 3D boxes in base_link (x forward, y left, z up), metres / radians."""

    centers: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    """[N x 3] box centres."""
    sizes: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    """[N x 3] length (along yaw), width, height."""
    yaw: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    """[N] heading of the length axis about +z, counter-clockwise from +x."""
    class_id: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    """[N] index into the class list."""
    score: np.ndarray = field(default_factory=lambda: np.ones(0, np.float32))
    """[N] confidence in [0, 1] (1 for ground truth)."""
    velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    """[N x 3] ground-plane velocity (zero when unknown)."""

    def __len__(self) -> int:
        return int(self.yaw.shape[0])

    @property
    def bev(self) -> np.ndarray:
        """[N x 5] (x, y, l, w, yaw) ground-plane boxes."""
        return np.concatenate([self.centers[:, :2], self.sizes[:, :2], self.yaw[:, None]], axis=1).astype(np.float64)

    def select(self, keep: np.ndarray) -> Boxes:
        """Subset by boolean mask or index array."""
        return Boxes(
            self.centers[keep], self.sizes[keep], self.yaw[keep], self.class_id[keep], self.score[keep],
            self.velocity[keep],
        )  # fmt: skip

    @staticmethod
    def concat(parts: list[Boxes]) -> Boxes:
        if not parts:
            return Boxes()
        return Boxes(*(np.concatenate([getattr(p, f) for p in parts]) for f in Boxes.__dataclass_fields__))


@dataclass
class Detections:
    """Output of one detector call."""

    boxes: Boxes
    """Detected boxes after NMS."""
    camera_only: bool
    """True when no usable radar points were given (radar branch fed an empty raster)."""
    bev_raster: np.ndarray | None = None
    """[S x S x 3] BEV-Point raster in [0, 1] (debug image), or None."""
