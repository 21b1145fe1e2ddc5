"""The node's base_link -> lidar extrinsic: read from the rig's sensors.yaml, checked to be rigid."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from seafuse_common.config import ConfigError
from seafuse_fusion.icp import extrinsics
from tests.helpers import ROOT

TIDAL_FLAT = ROOT / "bags" / "data" / "tidal_flat" / "sensors.yaml"


def test_sensors_file_gives_the_tilted_tidal_flat_mount():
    if not TIDAL_FLAT.is_file():
        pytest.skip("shipped tidal_flat bag missing")
    mat = extrinsics.base_to_lidar(np.eye(4).reshape(-1), str(TIDAL_FLAT))
    expected = yaml.safe_load(TIDAL_FLAT.read_text())["frames"]["lidar"]["base_link_to_sensor"]
    assert np.allclose(mat, expected)
    # The lidar's z axis points along base_link x (pitched ~88 deg): identity would be far off.
    assert mat[0, 2] > 0.99
    assert np.allclose(extrinsics.base_to_lidar(mat.reshape(-1)), mat)


def test_non_rigid_or_missing_extrinsic_is_a_config_error(tmp_path):
    scaled = np.diag([2.0, 1.0, 1.0, 1.0])
    with pytest.raises(ConfigError, match="not a rigid transform"):
        extrinsics.base_to_lidar(scaled.reshape(-1))
    with pytest.raises(ConfigError, match="not a rigid transform"):
        extrinsics.base_to_lidar(np.diag([1.0, 1.0, -1.0, 1.0]).reshape(-1))  # a reflection
    with pytest.raises(ConfigError, match="sensors_file"):
        extrinsics.base_to_lidar(np.eye(4).reshape(-1), str(tmp_path / "missing.yaml"))
    (tmp_path / "no_lidar.yaml").write_text("frames: {camera: {base_link_to_sensor: [[1, 0], [0, 1]]}}\n")
    with pytest.raises(ConfigError, match="frames.lidar"):
        extrinsics.base_to_lidar(np.eye(4).reshape(-1), str(tmp_path / "no_lidar.yaml"))
