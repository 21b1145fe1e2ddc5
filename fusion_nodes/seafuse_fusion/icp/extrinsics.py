"""The base_link -> lidar extrinsic of the ICP node: from its parameter or the rig's sensors.yaml.

The pose prior is a base_link pose and KISS-ICP estimates lidar poses; they are compared and fused
through this transform (prior_lidar = map_from_odom^-1 * prior_base * base_to_lidar). With a tilted
mount (tidal_flat: lidar pitched ~88 deg) an identity extrinsic puts the prior's motion on the
wrong axes and the fused odometry diverges, so the transform is checked to be rigid.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from seafuse_bags.config import ConfigError


def rigid(values, *, what: str) -> np.ndarray:
    """values (16, row-major) -> 4x4 rigid transform; ConfigError unless R is a rotation."""
    mat = np.asarray(values, dtype=np.float64).reshape(4, 4)
    rot = mat[:3, :3]
    if (
        not np.isfinite(mat).all()
        or not np.allclose(mat[3], [0.0, 0.0, 0.0, 1.0])
        or not np.allclose(rot.T @ rot, np.eye(3), atol=1e-4)
        or np.linalg.det(rot) < 0
    ):
        raise ConfigError(f"{what} is not a rigid transform (rotation + translation, last row 0 0 0 1)")
    return mat


def sensors_extrinsic(path: str | Path, sensor: str = "lidar") -> np.ndarray:
    """base_link -> sensor 4x4 from a sensors.yaml (frames.<sensor>.base_link_to_sensor)."""
    try:
        doc = yaml.safe_load(Path(path).read_text())
        values = doc["frames"][sensor]["base_link_to_sensor"]
        return rigid(np.asarray(values, dtype=np.float64).reshape(-1), what=f"{path}: frames.{sensor}")
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"sensors_file {path}: no frames.{sensor}.base_link_to_sensor 4x4 ({exc})") from exc


def base_to_lidar(base_to_lidar_values, sensors_file: str = "") -> np.ndarray:
    """The node's extrinsic: sensors_file when given, else the base_to_lidar parameter."""
    if sensors_file:
        return sensors_extrinsic(sensors_file)
    return rigid(base_to_lidar_values, what="base_to_lidar")
