"""Per-vehicle, per-mission settings of a suite, taken from the files the simulator stores beside
a bag (`sensors.yaml`), as an operator would configure them for a real rig.

Used by `seafuse demo`, the replay regression tests, `make bench-suite` and `make soak`, so every
replay of a shipped bag runs the nodes with the same rig configuration.
"""

from __future__ import annotations

from pathlib import Path

from seafuse_ros.launcher import Suite


def configure_for_rig(suite: Suite, bag_dir: str | Path) -> None:
    """Give the trainer, the ICP node (base_link -> lidar), the matcher (its panorama camera guess) and the sensor
    tf node (/tf_static) the rig's sensors.yaml beside the bag in `suite`; the trainer measures its scene box itself.

    Without the extrinsic the pose prior is fused on the wrong axes: tidal_flat's LiDAR is pitched
    about 88 deg, and the node's ATE there is 45 m instead of 0.93 m (issue 7)."""
    sensors = Path(bag_dir) / "sensors.yaml"
    for spec in suite.nodes:
        if spec.label in ("icp", "tf", "recon", "matcher") and sensors.is_file():
            spec.parameters["sensors_file"] = str(sensors)
