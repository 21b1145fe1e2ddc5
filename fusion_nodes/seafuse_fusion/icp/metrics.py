"""Cloud distance metrics of papers 002 and 004: Chamfer distance and cloud-to-cloud distance."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass
class CloudDistance:
    """Statistics of nearest-neighbour distances from every source point to the target, metres."""

    mean: float
    rmse: float
    std: float
    median: float
    max: float
    count: int

    def to_dict(self) -> dict:
        return asdict(self)


def nearest_distances(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """[N] distance of each source point [N x 3] to its nearest target point [M x 3]."""
    if len(source) == 0 or len(target) == 0:
        raise ValueError("cloud distance needs two non-empty clouds")
    dist, _ = cKDTree(target).query(source, k=1, workers=1)
    return dist


def cloud_to_cloud(source: np.ndarray, target: np.ndarray) -> CloudDistance:
    """Cloud-to-cloud (C2C) distance of source [N x 3] to target [M x 3] (one direction)."""
    d = nearest_distances(source, target)
    return CloudDistance(
        mean=float(d.mean()),
        rmse=float(np.sqrt(np.mean(d**2))),
        std=float(d.std()),
        median=float(np.median(d)),
        max=float(d.max()),
        count=len(d),
    )


def chamfer(a: np.ndarray, b: np.ndarray, *, squared: bool = False) -> float:
    """Symmetric Chamfer distance: mean NN distance a->b plus b->a (squared distances if asked)."""
    dab, dba = nearest_distances(a, b), nearest_distances(b, a)
    if squared:
        return float(np.mean(dab**2) + np.mean(dba**2))
    return float(dab.mean() + dba.mean())
