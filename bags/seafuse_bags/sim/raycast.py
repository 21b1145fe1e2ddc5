"""Open3D `RaycastingScene` wrapper: one mesh in, vectorised ray queries out."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from seafuse_bags.sim.geometry import Mesh


@dataclass
class Hits:
    """Result of casting N rays (misses have t = inf, triangle = -1, material = object = -1)."""

    t: np.ndarray
    """[N] ray parameter of the hit (distance if the directions are unit length)."""
    points: np.ndarray
    """[N x 3] world hit points (NaN for misses)."""
    normals: np.ndarray
    """[N x 3] unit triangle normals turned to face the ray origin."""
    material: np.ndarray
    """[N] material id of the hit triangle."""
    object_id: np.ndarray
    """[N] object id of the hit triangle (-1 background or miss)."""

    @property
    def hit(self) -> np.ndarray:
        return np.isfinite(self.t)


class Raycaster:
    """Ray casting against a `Mesh` (BVH built once per mesh)."""

    def __init__(self, mesh: Mesh) -> None:
        self.mesh = mesh
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(
            o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.triangles.astype(np.uint32))
        )

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> Hits:
        """Cast rays origins [N x 3] + t * directions [N x 3] (broadcastable) -> Hits."""
        origins = np.broadcast_to(origins, directions.shape)
        rays = np.concatenate([origins, directions], axis=1).astype(np.float32)
        ans = self._scene.cast_rays(o3d.core.Tensor(rays))
        t = ans["t_hit"].numpy().astype(np.float64)
        prim = ans["primitive_ids"].numpy().astype(np.int64)
        hit = np.isfinite(t)
        prim = np.where(hit, prim, 0)
        normals = ans["primitive_normals"].numpy().astype(np.float64)
        flip = np.sum(normals * directions, axis=1) > 0
        normals[flip] *= -1.0
        material = np.where(hit, self.mesh.material[prim], -1)
        object_id = np.where(hit, self.mesh.object_id[prim], -1)
        points = np.where(hit[:, None], origins + np.where(hit, t, 0.0)[:, None] * directions, np.nan)
        return Hits(t, points, normals, material, object_id)
