"""Point-to-plane Gauss-Newton ICP with a robust kernel (IRLS), on a cached target KD-tree.

Written out (instead of calling Open3D's ICP) because the result needs what Open3D does not
return: the per-iteration RMSE curve and the Hessian J^T J at the final pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from seafuse_fusion.icp import se3
from seafuse_fusion.icp.config import RefineConfig
from seafuse_fusion.icp.degeneracy import point_to_plane_jacobian


@dataclass
class Correspondences:
    """Nearest target neighbours of transformed source points within the max distance."""

    points: np.ndarray
    """[M x 3] transformed source points that have a neighbour."""
    targets: np.ndarray
    """[M x 3] their target neighbours."""
    normals: np.ndarray
    """[M x 3] target normals at the neighbours."""
    distances: np.ndarray
    """[M] point-to-point distances, metres."""
    num_source: int
    """Number of source points queried (fitness denominator)."""

    @property
    def residuals(self) -> np.ndarray:
        """[M] signed point-to-plane residuals, metres."""
        return np.einsum("ij,ij->i", self.normals, self.points - self.targets)

    @property
    def fitness(self) -> float:
        return len(self.distances) / max(self.num_source, 1)

    @property
    def inlier_rmse(self) -> float:
        return float(np.sqrt(np.mean(self.distances**2))) if len(self.distances) else 0.0


@dataclass
class RefineResult:
    transformation: np.ndarray
    iterations: int
    converged: bool
    rmse_curve: list[float] = field(default_factory=list)
    final: Correspondences | None = None


def match(points: np.ndarray, tree: cKDTree, target: np.ndarray, normals: np.ndarray, max_dist: float):
    """Correspondences of points [N x 3] (already transformed) against the target tree."""
    dist, idx = tree.query(points, k=1, distance_upper_bound=max_dist, workers=1)
    ok = np.isfinite(dist)
    idx = idx[ok]
    return Correspondences(points[ok], target[idx], normals[idx], dist[ok], len(points))


def kernel_weights(residuals: np.ndarray, kind: str, scale: float) -> np.ndarray:
    """IRLS weights of a robust kernel on residuals [M]."""
    a = np.abs(residuals) / scale
    if kind == "tukey":
        return np.where(a < 1.0, (1.0 - a**2) ** 2, 0.0)
    if kind == "huber":
        return np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-12))
    if kind == "cauchy":
        return 1.0 / (1.0 + a**2)
    return np.ones_like(a)


def gauss_newton_step(corr: Correspondences, config: RefineConfig) -> np.ndarray:
    """One IRLS step: the twist [6] that reduces the weighted point-to-plane residuals."""
    r = corr.residuals
    jac = point_to_plane_jacobian(corr.points, corr.normals)
    w = kernel_weights(r, config.kernel, config.kernel_scale)
    hessian = (jac * w[:, None]).T @ jac
    gradient = jac.T @ (w * r)
    # A tiny Levenberg damping keeps degenerate (planar) problems solvable: the step is then
    # zero along the unconstrained directions instead of arbitrary.
    damping = 1e-9 * max(np.trace(hessian), 1e-12)
    return -np.linalg.solve(hessian + damping * np.eye(6), gradient)


def refine(
    source: np.ndarray,
    tree: cKDTree,
    target: np.ndarray,
    normals: np.ndarray,
    init: np.ndarray,
    config: RefineConfig,
) -> RefineResult:
    """Coarse-to-fine refinement: a seeded random subset of the source first (cheap iterations far
    from the optimum), then all points for the final accuracy. Curves and iterations add up."""
    if not config.coarse_points or len(source) <= 2 * config.coarse_points:
        return refine_stage(source, tree, target, normals, init, config)
    rng = np.random.default_rng(config.seed)
    subset = source[rng.choice(len(source), config.coarse_points, replace=False)]
    first = refine_stage(subset, tree, target, normals, init, config)
    final = refine_stage(source, tree, target, normals, first.transformation, config)
    final.rmse_curve = first.rmse_curve[:-1] + final.rmse_curve
    final.iterations += first.iterations
    return final


def refine_stage(
    source: np.ndarray,
    tree: cKDTree,
    target: np.ndarray,
    normals: np.ndarray,
    init: np.ndarray,
    config: RefineConfig,
) -> RefineResult:
    """Align source [N x 3] to target [M x 3] (normals [M x 3], KD-tree) starting from init (4x4)."""
    transform = np.array(init, dtype=np.float64)
    curve: list[float] = []
    prev_mse = np.inf
    converged = False
    rot, trans = transform[:3, :3], transform[:3, 3]
    corr = match(source @ rot.T + trans, tree, target, normals, config.max_correspondence_distance)
    iterations = 0
    while iterations < config.max_iterations:
        iterations += 1
        curve.append(corr.inlier_rmse)
        if len(corr.distances) < 6:
            break
        step = gauss_newton_step(corr, config)
        transform = se3.exp(step) @ transform
        rot, trans = transform[:3, :3], transform[:3, 3]
        corr = match(source @ rot.T + trans, tree, target, normals, config.max_correspondence_distance)
        mse = float(np.mean(corr.residuals**2)) if len(corr.distances) else np.inf
        if abs(prev_mse - mse) < config.convergence_mse or np.linalg.norm(step) < config.convergence_pose:
            converged = True
            break
        prev_mse = mse
    curve.append(corr.inlier_rmse)
    return RefineResult(transform, iterations, converged, curve, corr)
