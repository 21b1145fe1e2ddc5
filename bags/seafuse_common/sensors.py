"""The rig's sensor extrinsics from its sensor description, `sensors.yaml` (beside a simulated or
imported bag, or the suite's own): frames.<sensor>.{frame_id, base_link_to_sensor (4 x 4)}.

Plain YAML and NumPy (no rclpy): the ICP node reads its LiDAR extrinsic here, the sensor tf node
publishes every one on /tf_static.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from seafuse_common.config import ConfigError


def rigid(values, *, what: str) -> np.ndarray:
    """values (16, row-major) -> 4x4 rigid transform.

    Raises:
        ConfigError: R is not a rotation or the last row is not 0 0 0 1.
    """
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


def _frames(path: str | Path) -> dict:
    try:
        frames = yaml.safe_load(Path(path).read_text())["frames"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise ConfigError(f"sensors_file {path}: no frames mapping ({exc})") from exc
    if not isinstance(frames, dict):
        raise ConfigError(f"sensors_file {path}: frames must map sensor names to entries")
    return frames


def sensors_extrinsic(path: str | Path, sensor: str = "lidar") -> np.ndarray:
    """base_link -> sensor 4x4 from a sensors.yaml (frames.<sensor>.base_link_to_sensor).

    Raises:
        ConfigError: the file, the entry or a rigid 4 x 4 is missing.
    """
    frames = _frames(path)
    try:
        values = np.asarray(frames[sensor]["base_link_to_sensor"], dtype=np.float64).reshape(-1)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"sensors_file {path}: no frames.{sensor}.base_link_to_sensor 4x4 ({exc})") from exc
    if values.size != 16:
        raise ConfigError(
            f"sensors_file {path}: frames.{sensor}.base_link_to_sensor has {values.size} values, not 4 x 4"
        )
    return rigid(values, what=f"{path}: frames.{sensor}")


def sensor_frames(path: str | Path) -> dict[str, np.ndarray]:
    """{frame_id: base_link -> frame 4 x 4} of every sensor in a sensors.yaml, one per frame_id (the
    first entry of a frame wins: the simulator also lists the LiDAR's ambient view under frame lidar).

    Raises:
        ConfigError: unreadable file, an entry without frame_id, or a transform that is not rigid.
    """
    out: dict[str, np.ndarray] = {}
    for sensor, entry in _frames(path).items():
        frame = entry.get("frame_id") if isinstance(entry, dict) else None
        if not frame:
            raise ConfigError(f"sensors_file {path}: frames.{sensor} has no frame_id")
        if frame not in out:
            out[frame] = sensors_extrinsic(path, sensor)
    return out


def sensor_to_sensor(path: str | Path, *, source: str, target: str) -> np.ndarray:
    """target <- source 4x4 (p_target = T p_source) from a sensors.yaml, e.g. lidar -> camera_optical for
    projecting LiDAR points into the camera: inv(base_link_to_target) @ base_link_to_source.

    Raises:
        ConfigError: either entry is missing or not rigid.
    """
    return np.linalg.inv(sensors_extrinsic(path, target)) @ sensors_extrinsic(path, source)


@dataclass(frozen=True)
class LidarBeams:
    """The rays a spinning LiDAR sweeps: what tells a ray without a return from a ray it never cast."""

    vfov_deg: tuple[float, float]
    """Lowest and highest beam elevation in the LiDAR frame, deg."""
    rings: int
    """Beams, >= 2."""
    max_range_m: float
    """Farthest return, metres: a swept ray without a return is empty up to here."""

    @property
    def gap_deg(self) -> float:
        """Angle within which a swept ray meets a return where a surface returned one: 1.5 ring spacings, so one
        dropped return is allowed, deg."""
        return 1.5 * (self.vfov_deg[1] - self.vfov_deg[0]) / (self.rings - 1)


def lidar_beams(path: str | Path) -> LidarBeams | None:
    """The beams of frames.lidar.config (vfov_deg, rings, max_range) in a sensors.yaml; None when the file
    describes no beams.

    Raises:
        ConfigError: the file is unreadable, vfov_deg is not (low, high) with low < high, rings < 2 or
            max_range <= 0.
    """
    entry = _frames(path).get("lidar")
    config = entry.get("config") if isinstance(entry, dict) else None
    if not isinstance(config, dict) or not {"vfov_deg", "rings", "max_range"} <= set(config):
        return None
    try:
        low, high = (float(v) for v in config["vfov_deg"])
        beams = LidarBeams((low, high), int(config["rings"]), float(config["max_range"]))
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            f"sensors_file {path}: frames.lidar.config needs vfov_deg [low, high], rings and max_range ({exc})"
        ) from exc
    if not (low < high and beams.rings >= 2 and beams.max_range_m > 0):
        raise ConfigError(
            f"sensors_file {path}: frames.lidar.config needs vfov_deg low < high, rings >= 2, max_range > 0"
        )
    return beams


def sensor_intrinsics(path: str | Path, sensor: str = "camera") -> tuple[np.ndarray, int, int] | None:
    """(K [3 x 3], width, height in px) of frames.<sensor>.intrinsics in a sensors.yaml; None when the sensor
    has no intrinsics entry.

    Raises:
        ConfigError: the file is unreadable, or the entry lacks k (3 x 3, fx > 0), width or height (> 0).
    """
    entry = _frames(path).get(sensor)
    intrinsics = entry.get("intrinsics") if isinstance(entry, dict) else None
    if intrinsics is None:
        return None
    try:
        k = np.asarray(intrinsics["k"], dtype=np.float64).reshape(3, 3)
        width, height = int(intrinsics["width"]), int(intrinsics["height"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(
            f"sensors_file {path}: frames.{sensor}.intrinsics needs k (3 x 3), width, height ({exc})"
        ) from exc
    if not (k[0, 0] > 0 and width > 0 and height > 0):
        raise ConfigError(f"sensors_file {path}: frames.{sensor}.intrinsics k[0][0], width and height must be > 0")
    return k, width, height
