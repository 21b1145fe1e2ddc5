"""Cloud-to-cloud registration (paper 002): preprocessing, prior / centroid / global
initialisation, point-to-plane refinement with a robust kernel, covariance and degeneracy.

    registrar = CloudRegistrar(RegistrationConfig())
    target = registrar.prepare(map_xyz)          # cache the map once
    result = registrar.register(scan_xyz, target, init=T_prior)
    result.transformation                        # 4x4, p_target = T @ p_source
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from seafuse_fusion.icp import degeneracy
from seafuse_fusion.icp.config import RegistrationConfig
from seafuse_fusion.icp.global_init import centroid_init, fpfh, global_align
from seafuse_fusion.icp.lookup import LookupGrid
from seafuse_fusion.icp.preprocess import downsample
from seafuse_fusion.icp.refine import RefineResult, refine


@dataclass
class PreparedCloud:
    """A preprocessed cloud with what registration needs, cached (use for a map / fixed target)."""

    points: np.ndarray
    """[N x 3] down-sampled, outlier-free points, metres."""
    normals: np.ndarray
    """[N x 3] unit normals."""
    tree: cKDTree | None
    """KD-tree over points (None for a source-only cloud)."""
    raw: np.ndarray
    """[M x 3] the input points (for the coarse global level, which filters non-finite ones)."""
    _coarse: tuple | None = field(default=None, repr=False)
    _lookup: LookupGrid | None = field(default=None, repr=False)

    def lookup(self, registrar: CloudRegistrar) -> LookupGrid | None:
        """Approximate-NN grid over the target (None when disabled), created once, filled lazily."""
        cfg = registrar.config.refine
        if self._lookup is None and cfg.lookup_resolution > 0 and self.tree is not None:
            self._lookup = LookupGrid(
                self.tree,
                self.points,
                resolution=cfg.lookup_resolution,
                max_dist=cfg.max_correspondence_distance,
                max_cells=cfg.lookup_max_cells,
            )
            self._lookup.fill()
        return self._lookup

    def coarse(self, registrar: CloudRegistrar):
        """(coarse Open3D cloud, FPFH features), computed once."""
        if self._coarse is None:
            cfg = registrar.config
            cloud = downsample(self.raw, cfg.preprocess, voxel_size=cfg.global_init.voxel_size)
            self._coarse = (cloud, fpfh(cloud, cfg.global_init.feature_radius))
        return self._coarse


@dataclass
class RegistrationResult:
    """Outcome of one registration (fields as in seafuse_msgs/Registration)."""

    transformation: np.ndarray
    """4x4, maps source points into the target frame."""
    covariance: np.ndarray
    """6x6, order (x, y, z, roll, pitch, yaw), sigma^2 H^-1 at the final pose."""
    fitness: float
    """Fraction of down-sampled source points with a target neighbour within max_correspondence_distance."""
    inlier_rmse: float
    """RMS point-to-point distance of those inliers, metres."""
    max_correspondence_distance: float
    iterations: int
    """Gauss-Newton iterations of the refinement that produced the result."""
    rmse_curve: list[float]
    """Inlier RMSE before each iteration and after the last one, metres."""
    converged: bool
    degenerate: bool
    hessian_eigenvalues: np.ndarray
    """[6] ascending eigenvalues of the normalised Hessian (see degeneracy.analyse)."""
    runtime_s: float
    initialisation: str
    """What the final result started from: prior, centroid or global."""
    num_source: int
    num_target: int

    def to_dict(self) -> dict:
        """JSON-friendly dict (lists instead of arrays; the matrix under the key transform)."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        out["transform"] = out.pop("transformation")
        for key in ("transform", "covariance", "hessian_eigenvalues"):
            out[key] = np.asarray(out[key]).tolist()
        out["rmse_curve"] = [float(v) for v in self.rmse_curve]
        return out


class CloudRegistrar:
    """Registers a source cloud to a target cloud; stateless apart from its config."""

    def __init__(self, config: RegistrationConfig | None = None) -> None:
        self.config = config or RegistrationConfig()

    def prepare(self, xyz: np.ndarray, *, as_target: bool = True) -> PreparedCloud:
        """[N x 3] -> PreparedCloud (raises CloudError when too few valid points remain).

        A source needs neither normals nor a KD-tree (point-to-plane uses the target's), so
        as_target=False skips both.
        """
        cloud = downsample(xyz, self.config.preprocess, normals=as_target)
        points = np.asarray(cloud.points)
        raw = np.asarray(xyz, dtype=np.float64)  # filtered by downsample() if the coarse level is needed
        if not as_target:
            return PreparedCloud(points, np.zeros((0, 3)), None, raw)
        return PreparedCloud(points, np.asarray(cloud.normals), cKDTree(points), raw)

    def register(self, source, target, *, init: np.ndarray | None = None) -> RegistrationResult:
        """Align source to target ([N x 3] arrays or PreparedCloud); init is the 4x4 prior, if any."""
        start = time.perf_counter()
        src = source if isinstance(source, PreparedCloud) else self.prepare(source, as_target=False)
        # A target prepared by the caller is reused (a map): only then is the lookup grid worth it.
        lookup = target.lookup(self) if isinstance(target, PreparedCloud) else None
        tgt = target if isinstance(target, PreparedCloud) else self.prepare(target)
        cfg = self.config.global_init
        candidates: list[tuple[str, RefineResult]] = []
        if init is not None and cfg.mode != "always":
            # In auto mode a hopeless coarse stage is not polished: the global fallback follows.
            abort = cfg.min_fitness if cfg.mode == "auto" else None
            candidates.append(("prior", self._refine(src, tgt, init, lookup, abort_below=abort)))
        poor = not candidates or candidates[0][1].final.fitness < cfg.min_fitness
        if cfg.mode == "always" or (cfg.mode == "auto" and poor):
            src_coarse, src_feat = src.coarse(self)
            tgt_coarse, tgt_feat = tgt.coarse(self)
            coarse = global_align(src_coarse, src_feat, tgt_coarse, tgt_feat, cfg)
            candidates.append(("global", self._refine(src, tgt, coarse, lookup)))
        # Without a prior the centroids are the paper's initialisation; after a good global result
        # (fitness >= min_fitness) their refinement is skipped: it only ever won where global failed.
        if init is None and cfg.mode != "always" and all(c[1].final.fitness < cfg.min_fitness for c in candidates):
            candidates.append(("centroid", self._refine(src, tgt, centroid_init(src.points, tgt.points), lookup)))
        kind, best = max(candidates, key=lambda c: (round(c[1].final.fitness, 3), -c[1].final.inlier_rmse))
        if best.aborted:  # the global result was worse still: finish the prior's refinement after all
            best = self._refine(src, tgt, best.transformation, lookup)
        return self._result(kind, best, src, tgt, time.perf_counter() - start)

    def _refine(self, src, tgt, init: np.ndarray, lookup=None, *, abort_below: float | None = None) -> RefineResult:
        return refine(
            src.points,
            tgt.tree,
            tgt.points,
            tgt.normals,
            init,
            self.config.refine,
            lookup=lookup,
            abort_below=abort_below,
        )

    def _result(self, kind: str, res: RefineResult, src, tgt, elapsed: float) -> RegistrationResult:
        corr = res.final
        report = degeneracy.analyse(corr.targets, corr.normals, self.config.degeneracy)
        jac = degeneracy.point_to_plane_jacobian(corr.points, corr.normals)
        r = corr.residuals
        variance = float(r @ r / max(len(r) - 6, 1))
        return RegistrationResult(
            transformation=res.transformation,
            covariance=degeneracy.covariance(jac.T @ jac, variance),
            fitness=float(corr.fitness),
            inlier_rmse=corr.inlier_rmse,
            max_correspondence_distance=self.config.refine.max_correspondence_distance,
            iterations=res.iterations,
            rmse_curve=res.rmse_curve,
            converged=res.converged,
            degenerate=report.degenerate,
            hessian_eigenvalues=report.eigenvalues,
            runtime_s=elapsed,
            initialisation=kind,
            num_source=len(src.points),
            num_target=len(tgt.points),
        )


def read_cloud(path) -> np.ndarray:
    """PLY / PCD / XYZ file -> [N x 3] float64 (Open3D reader)."""
    cloud = o3d.io.read_point_cloud(str(path))
    return np.asarray(cloud.points, dtype=np.float64)
