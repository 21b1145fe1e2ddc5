"""Per-vehicle, per-mission settings of a suite, taken from the files the simulator stores beside
a bag (`scene_mesh.ply`, `sensors.yaml`), as an operator would configure them for a real rig.

Used by `seafuse demo`, the replay regression tests, `make bench-suite` and `make soak`, so every
replay of a shipped bag runs the nodes with the same rig configuration.
"""

from __future__ import annotations

from pathlib import Path

from seafuse_bags.launcher import Suite

SURVEY_MARGIN_M = 2.0


def mission_area(bag_dir: str | Path) -> list[float]:
    """The survey area the trainer reconstructs, [xmin, ymin, zmin, xmax, ymax, zmax] in map: the
    extent of the scene mesh beside the bag with a SURVEY_MARGIN_M margin."""
    import open3d as o3d

    box = o3d.io.read_triangle_mesh(str(Path(bag_dir) / "scene_mesh.ply")).get_axis_aligned_bounding_box()
    lo, hi = box.get_min_bound() - SURVEY_MARGIN_M, box.get_max_bound() + SURVEY_MARGIN_M
    return [float(v) for v in (*lo, *hi)]


def configure_for_rig(suite: Suite, bag_dir: str | Path) -> None:
    """Set the trainer's survey area, and the rig's sensors.yaml for the ICP node (base_link -> lidar) and
    the sensor tf node (/tf_static) in `suite`.

    Without the extrinsic the pose prior is fused on the wrong axes: tidal_flat's LiDAR is pitched
    about 88 deg, and the node's ATE there is 45 m instead of 0.93 m (issue 7)."""
    bag_dir = Path(bag_dir)
    for spec in suite.nodes:
        if spec.label == "recon" and (bag_dir / "scene_mesh.ply").is_file():
            spec.parameters["aabb"] = mission_area(bag_dir)
        if spec.label in ("icp", "tf") and (bag_dir / "sensors.yaml").is_file():
            spec.parameters["sensors_file"] = str(bag_dir / "sensors.yaml")
