"""Point-to-plane Gauss-Newton ICP with a robust kernel (IRLS), on a cached target KD-tree.

Written out (instead of calling Open3D's ICP) because the result needs what Open3D does not
return: the per-iteration RMSE curve and the Hessian J^T J at the final pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from seafuse_fusion.icp import se3
from seafuse_fusion.icp.config import RefineConfig
from seafuse_fusion.icp.degeneracy import point_to_plane_jacobian
from seafuse_fusion.icp.lookup import LookupGrid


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
    last_step: float = float("inf")
    """Norm of the last pose update (translation m + rotation rad)."""
    aborted: bool = False
    """Stopped after the coarse stage (see refine's abort_below): final is on the subset."""


def match(points: np.ndarray, tree: cKDTree | LookupGrid, target: np.ndarray, normals: np.ndarray, max_dist: float):
    """Correspondences of points [N x 3] (already transformed) against the target tree (exact) or
    lookup grid (approximate, see seafuse_fusion.icp.lookup)."""
    if isinstance(tree, LookupGrid):
        dist, idx = tree.query(points)
    else:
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
    *,
    lookup: LookupGrid | None = None,
    abort_below: float | None = None,
) -> RefineResult:
    """Coarse-to-fine refinement: a seeded random subset of the source first (cheap iterations far
    from the optimum), then all points for the final accuracy. Curves and iterations add up.

    With a lookup grid both stages match approximately, and a last stage of at most
    exact_iterations on the KD-tree gives the final pose and the reported correspondences.
    abort_below: return the coarse stage (aborted=True) when its fitness is below this: the later
    stages only polish the same minimum, and the caller falls back to global initialisation."""
    search, approx = tree, config
    if lookup is not None:
        search = lookup
        approx = replace(config, convergence_pose=max(config.convergence_pose, config.lookup_convergence_pose))
    stages: list[RefineResult] = []
    if config.coarse_points and len(source) > 2 * config.coarse_points:
        rng = np.random.default_rng(config.seed)
        subset = source[rng.choice(len(source), config.coarse_points, replace=False)]
        stages.append(refine_stage(subset, search, target, normals, init, approx))
        if abort_below is not None and stages[0].final.fitness < abort_below:
            stages[0].aborted = True
            return stages[0]
    start = stages[-1].transformation if stages else init
    stages.append(refine_stage(source, search, target, normals, start, approx))
    if lookup is not None:
        exact = replace(config, max_iterations=config.exact_iterations)
        stages.append(refine_stage(source, tree, target, normals, stages[-1].transformation, exact))
        # Converged: the grid iterations did, and the exact ones only corrected the grid's bias.
        stages[-1].converged = stages[-1].converged or (
            stages[-2].converged and stages[-1].last_step < config.lookup_convergence_pose
        )
    final = stages[-1]
    final.rmse_curve = [v for stage in stages[:-1] for v in stage.rmse_curve[:-1]] + final.rmse_curve
    final.iterations = sum(stage.iterations for stage in stages)
    return final


def refine_stage(
    source: np.ndarray,
    tree: cKDTree | LookupGrid,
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
    iterations, last_step = 0, float("inf")
    while iterations < config.max_iterations:
        iterations += 1
        curve.append(corr.inlier_rmse)
        if len(corr.distances) < 6:
            break
        step = gauss_newton_step(corr, config)
        last_step = float(np.linalg.norm(step))
        transform = se3.exp(step) @ transform
        rot, trans = transform[:3, :3], transform[:3, 3]
        corr = match(source @ rot.T + trans, tree, target, normals, config.max_correspondence_distance)
        mse = float(np.mean(corr.residuals**2)) if len(corr.distances) else np.inf
        if abs(prev_mse - mse) < config.convergence_mse or last_step < config.convergence_pose:
            converged = True
            break
        prev_mse = mse
    curve.append(corr.inlier_rmse)
    return RefineResult(transform, iterations, converged, curve, corr, last_step)
