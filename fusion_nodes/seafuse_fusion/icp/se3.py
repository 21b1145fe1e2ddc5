"""Small SE(3) helpers. Twist order everywhere is (x, y, z, roll, pitch, yaw) as in
seafuse_msgs/Registration: a translation and a rotation vector (small-angle roll/pitch/yaw)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def exp(xi: np.ndarray) -> np.ndarray:
    """[6] (t, rotation vector) -> 4x4; translation is applied after the rotation (decoupled)."""
    out = np.eye(4)
    out[:3, :3] = Rotation.from_rotvec(np.asarray(xi[3:], dtype=np.float64)).as_matrix()
    out[:3, 3] = xi[:3]
    return out


def log(mat: np.ndarray) -> np.ndarray:
    """4x4 -> [6] (t, rotation vector), inverse of exp."""
    return np.concatenate([mat[:3, 3], Rotation.from_matrix(mat[:3, :3]).as_rotvec()])


def translation(vec) -> np.ndarray:
    """4x4 pure translation."""
    out = np.eye(4)
    out[:3, 3] = vec
    return out


def pose_error(estimate: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """(translation error m, rotation error deg) of estimate relative to reference."""
    delta = np.linalg.inv(reference) @ estimate
    angle = np.degrees(np.linalg.norm(Rotation.from_matrix(delta[:3, :3]).as_rotvec()))
    return float(np.linalg.norm(delta[:3, 3])), float(angle)


def random_perturbation(rng: np.random.Generator, *, angle_deg: tuple[float, float], dist_m: tuple[float, float]):
    """4x4 with a rotation of uniform angle in angle_deg about a random axis and a translation of
    uniform length in dist_m in a random direction (the perturbation bands of the benchmark)."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    xi = np.concatenate([direction * rng.uniform(*dist_m), axis * np.radians(rng.uniform(*angle_deg))])
    return exp(xi)
