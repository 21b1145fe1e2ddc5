"""Degeneracy of a point-to-plane registration from its Hessian (Zhang et al. 2016 style).

Flat tidal flats and open water constrain only some directions of the pose: on a plane, the
two in-plane translations and the rotation about the normal leave every residual unchanged, so
the corresponding eigenvalues of J^T J vanish. The Hessian is analysed about the cloud centroid
with rotations scaled by a length (rad -> m), so that eigenvalues of translations and rotations
are comparable and a single ratio threshold works on any scene size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from seafuse_fusion.icp import se3
from seafuse_fusion.icp.config import DegeneracyConfig


def point_to_plane_jacobian(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Jacobian of r_i = n_i . (p_i + w x p_i + t - q_i) w.r.t. (t, w): [N x 3], [N x 3] -> [N x 6]."""
    return np.concatenate([normals, np.cross(points, normals)], axis=1)


@dataclass
class DegeneracyReport:
    """Eigen-analysis of the (centred, scaled, per-point) point-to-plane Hessian."""

    eigenvalues: np.ndarray
    """[6] ascending eigenvalues of the normalised Hessian (unit: 1, per point)."""
    eigenvectors: np.ndarray
    """[6 x 6] columns are the eigenvectors, in centred scaled twist coordinates."""
    degenerate: bool
    """True when at least one direction is unconstrained."""
    unconstrained: np.ndarray
    """[K x 6] unconstrained directions (rows), centred scaled twist coordinates."""
    centre: np.ndarray
    """[3] rotation centre used for the analysis (cloud centroid), metres."""
    length_scale: float
    """Length used to scale rotations, metres."""


def analyse(points: np.ndarray, normals: np.ndarray, config: DegeneracyConfig) -> DegeneracyReport:
    """Eigen-analysis of J^T J for points [N x 3] with normals [N x 3] (target frame, matched points)."""
    centre = points.mean(axis=0) if len(points) else np.zeros(3)
    centred = points - centre
    length = config.length_scale or float(np.sqrt((centred**2).sum(axis=1).mean()) or 1.0)
    jac = point_to_plane_jacobian(centred, normals)
    jac[:, 3:] /= length
    hessian = jac.T @ jac / max(len(points), 1)
    values, vectors = np.linalg.eigh(hessian)
    values = np.clip(values, 0.0, None)
    weak = values < config.eigen_ratio_threshold * max(values[-1], 1e-300)
    return DegeneracyReport(
        eigenvalues=values,
        eigenvectors=vectors,
        degenerate=bool(weak.any()),
        unconstrained=vectors[:, weak].T.copy(),
        centre=centre,
        length_scale=length,
    )


def fuse_prior(estimate: np.ndarray, prior: np.ndarray, report: DegeneracyReport) -> np.ndarray:
    """Move `estimate` (4x4) towards `prior` (4x4) along the unconstrained directions only.

    The left error E = prior * estimate^-1 is expressed about the analysis centre, projected on
    the unconstrained subspace and re-applied: constrained directions keep the ICP value.
    """
    if not report.degenerate:
        return estimate
    centre = se3.translation(-report.centre)
    error = centre @ prior @ np.linalg.inv(estimate) @ np.linalg.inv(centre)
    xi = se3.log(error)
    xi[3:] *= report.length_scale
    basis = report.unconstrained
    xi = basis.T @ (basis @ xi)
    xi[3:] /= report.length_scale
    return np.linalg.inv(centre) @ se3.exp(xi) @ centre @ estimate


def prior_disagreement(estimate: np.ndarray, prior: np.ndarray, report: DegeneracyReport) -> tuple[float, float]:
    """(metres, degrees) of prior * estimate^-1 on the constrained directions only: what the scan
    measured and the prior contradicts. Large and persistent = the prior is not comparable with the
    scans (a wrong base_link -> lidar extrinsic, a prior in another frame), not just GNSS noise."""
    centre = se3.translation(-report.centre)
    xi = se3.log(centre @ prior @ np.linalg.inv(estimate) @ np.linalg.inv(centre))
    xi[3:] *= report.length_scale
    basis = report.unconstrained
    xi = xi - basis.T @ (basis @ xi)
    xi[3:] /= report.length_scale
    return float(np.linalg.norm(xi[:3])), float(np.degrees(np.linalg.norm(xi[3:])))


def covariance(hessian: np.ndarray, residual_variance: float, *, floor_ratio: float = 1e-9) -> np.ndarray:
    """6x6 covariance sigma^2 H^-1, with eigenvalues floored so unconstrained directions get a huge,
    finite variance instead of an exception."""
    values, vectors = np.linalg.eigh(hessian)
    floor = floor_ratio * max(values[-1], 1e-300)
    inv = 1.0 / np.clip(values, floor, None)
    cov = (vectors * inv) @ vectors.T * residual_variance
    return 0.5 * (cov + cov.T)
