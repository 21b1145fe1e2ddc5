"""Approximate nearest-neighbour lookup on a fixed target: a dense voxel grid of cell -> nearest
target point, filled lazily from the exact KD-tree.

KD-tree queries are ~80 % of a registration. Gauss-Newton iterations far from the optimum do not
need the exact neighbour (point-to-plane residuals hardly change between neighbouring points of
one surface), so they use this grid: one floor, one gather per point. A cell stores the target
point nearest to its centre (at most half a cell diagonal from the query's true neighbour); cells
are resolved on first use by one batched KD-tree query and kept, so repeated registrations to the
same target (a map, the bench) get cheaper as the grid fills. The final iterations stay exact.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

UNKNOWN = -2
EMPTY = -1


class LookupGrid:
    """Dense cell grid over the target's bounding box grown by max_dist (no target beyond it)."""

    def __init__(self, tree: cKDTree, points: np.ndarray, *, resolution: float, max_dist: float, max_cells: int):
        """points [N x 3] are the tree's; resolution grows until the grid has at most max_cells."""
        lo, hi = points.min(axis=0) - max_dist, points.max(axis=0) + max_dist
        extent = np.maximum(hi - lo, 1e-9)
        res = max(resolution, float(np.cbrt(np.prod(extent) / max_cells)))
        self.shape = np.maximum(np.ceil(extent / res).astype(np.int64), 1)
        self.resolution, self.origin, self.max_dist = res, lo, max_dist
        self._tree = tree
        self._cells = np.full(int(np.prod(self.shape)), UNKNOWN, dtype=np.int32)
        self._strides = np.array([self.shape[1] * self.shape[2], self.shape[2], 1], dtype=np.int64)
        # A cell's nearest point serves any query in the cell: search up to half a diagonal farther.
        self._cell_radius = max_dist + 0.5 * np.sqrt(3.0) * res
        self.resolved = 0

    def fill(self) -> None:
        """Resolve every cell that can hold a neighbour now (one batched KD query over the band of
        cells within the cell radius of the target, found by a distance transform); the rest is
        EMPTY. For a target reused many times: afterwards a lookup is a pure gather."""
        occupied = np.zeros(self._cells.size, dtype=bool)
        ijk = np.floor((self._tree.data - self.origin) / self.resolution).astype(np.int64)
        occupied[np.clip(ijk, 0, self.shape - 1) @ self._strides] = True
        cells_away = ndimage.distance_transform_edt(~occupied.reshape(tuple(self.shape)))
        band = np.flatnonzero(cells_away.reshape(-1) * self.resolution <= self._cell_radius + self.resolution)
        self._cells[:] = EMPTY
        self._resolve(band)

    def query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """points [M x 3] -> (distance [M], index [M]) like cKDTree.query: inf / N where none."""
        n = self._tree.n
        ijk = np.floor((points - self.origin) / self.resolution).astype(np.int64)
        inside = ((ijk >= 0) & (ijk < self.shape)).all(axis=1)
        flat = ijk[inside] @ self._strides
        idx = self._cells[flat]
        unknown = idx == UNKNOWN
        if unknown.any():
            self._resolve(np.unique(flat[unknown]))
            idx = self._cells[flat]
        out_idx = np.full(len(points), n, dtype=np.int64)
        out_idx[inside] = np.where(idx >= 0, idx, n)
        dist = np.full(len(points), np.inf)
        hit = out_idx < n
        dist[hit] = np.linalg.norm(points[hit] - self._tree.data[out_idx[hit]], axis=1)
        far = dist > self.max_dist
        out_idx[far], dist[far] = n, np.inf
        return dist, out_idx

    def _resolve(self, flat: np.ndarray) -> None:
        """Nearest target point of each cell centre (EMPTY when none within the cell radius)."""
        ijk = np.stack([flat // self._strides[0], (flat // self._strides[1]) % self.shape[1], flat % self.shape[2]], 1)
        centres = self.origin + (ijk + 0.5) * self.resolution
        dist, idx = self._tree.query(centres, k=1, distance_upper_bound=self._cell_radius, workers=1)
        self._cells[flat] = np.where(np.isfinite(dist), idx, EMPTY).astype(np.int32)
        self.resolved += len(flat)
