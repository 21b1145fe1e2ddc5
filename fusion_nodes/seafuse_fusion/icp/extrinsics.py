"""The base_link -> lidar extrinsic of the ICP node: from its parameter or the rig's sensors.yaml.

The pose prior is a base_link pose and KISS-ICP estimates lidar poses; they are compared and fused
through this transform (prior_lidar = map_from_odom^-1 * prior_base * base_to_lidar). With a tilted
mount (tidal_flat: lidar pitched ~88 deg) an identity extrinsic puts the prior's motion on the
wrong axes and the fused odometry diverges, so the transform is checked to be rigid.
"""

from __future__ import annotations

import numpy as np

from seafuse_common.sensors import rigid, sensors_extrinsic


def base_to_lidar(base_to_lidar_values, sensors_file: str = "") -> np.ndarray:
    """The node's extrinsic: sensors_file when given, else the base_to_lidar parameter."""
    if sensors_file:
        return sensors_extrinsic(sensors_file)
    return rigid(base_to_lidar_values, what="base_to_lidar")
