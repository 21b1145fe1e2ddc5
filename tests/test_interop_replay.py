"""Interoperability under load: a shipped bag (harbor; tidal_flat for the trainer) is replayed
(lockstep) through one node at a time, started by `seafuse launch`, and the third-party subscriber
of tests/test_interop.py (plain rclpy, no SeaFuse on its path) receives that node's standard-typed
outputs.

Its own module, so that test_interop's module-scoped four-node suite (which has nodes of the same
names) is shut down before these run: two `/icp_aligner` nodes would both answer the lockstep player.
"""

from __future__ import annotations

import pytest
import yaml

from tests.helpers import ROOT
from tests.seafuse_ros.test_launch import LaunchProcess
from tests.test_interop import start_subscriber, subscriber_report

HARBOR = ROOT / "bags" / "data" / "harbor"
TIDAL = ROOT / "bags" / "data" / "tidal_flat"
CAMERA = ["/camera/image_raw", "/camera/camera_info"]
# The trainer in worker-thread mode (as onboard) with short output periods: it trains on while the
# subscriber waits, and its preview, cloud and mesh carry content after some 10-60 s of training.
RECON = {
    "steps_per_keyframe": 0, "preview_period_s": 2.0, "export_period_s": 5.0, "profile": "budget",
    "resume": False, "checkpoint_period_s": 0.0,
}  # fmt: skip

# (bag, suite label, executable, node name, parameters, input topics, bag offset s, [(output, type, frame)])
REPLAY_OUTPUTS = [
    pytest.param(
        HARBOR, "icp", "icp_node", "/icp_aligner", {}, ["/lidar/points", "/nav/odom"], 0.0,
        [
            ("/icp/odom", "nav_msgs/msg/Odometry", "map"),
            ("/icp/registered_scan", "sensor_msgs/msg/PointCloud2", None),
            ("/icp/local_map", "sensor_msgs/msg/PointCloud2", None),
        ],
        id="icp",
    ),
    pytest.param(
        HARBOR, "matcher", "matcher_node", "/cross_modal_matcher", {"publish_overlay": True}, [*CAMERA, "/lidar/ambient"], 8.0,
        [("/matcher/overlay", "sensor_msgs/msg/Image", None)],
        id="matcher",
    ),
    pytest.param(
        HARBOR, "detector", "detector_node", "/bev_detector", {"publish_bev_image": True, "radar_wait_s": 30.0},
        [*CAMERA, "/radar/points"], 8.0,
        [
            ("/detector/markers", "visualization_msgs/msg/MarkerArray", None),
            ("/detector/bev_image", "sensor_msgs/msg/Image", None),
        ],
        id="detector",
    ),
    pytest.param(
        TIDAL, "recon", "recon_trainer", "/recon_trainer", RECON, [*CAMERA, "/camera/pose"], 0.0,
        [
            ("/recon/preview/image", "sensor_msgs/msg/Image", "map"),
            ("/recon/preview/depth", "sensor_msgs/msg/Image", "map"),
            ("/recon/cloud", "sensor_msgs/msg/PointCloud2", "map"),
            ("/recon/mesh", "visualization_msgs/msg/Marker", "map"),
        ],
        id="recon",
    ),
]  # fmt: skip


@pytest.mark.parametrize("bag, label, executable, node_name, parameters, inputs, offset_s, outputs", REPLAY_OUTPUTS)
def test_third_party_subscriber_receives_outputs_of_a_replay(
    ros_node, tmp_path, bag, label, executable, node_name, parameters, inputs, offset_s, outputs
):
    if not (bag / "metadata.yaml").is_file():
        pytest.skip(f"shipped bag {bag.name} missing")
    from seafuse_bags.ros.player import BagPlayer

    node, _ = ros_node
    params = ROOT / "ros_ws" / "config" / f"{label}.yaml"
    spec = {"executable": executable, "params_files": [{"path": str(params), "optional": True}]}
    if parameters:
        spec["parameters"] = dict(parameters)
    if label == "recon":  # outputs in this test's tmp
        spec["parameters"].update(output_dir=str(tmp_path / "recon"))
    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({"suite": "interop_replay", "nodes": {label: spec}}))
    launch = LaunchProcess(str(suite))
    # The subscriber exits as soon as it has every topic; its deadline must outlast the player's
    # discovery wait plus the replay on a loaded 2-core machine.
    subscriber = start_subscriber(tmp_path, [(topic, msg_type) for topic, msg_type, _ in outputs], timeout_s=300.0)
    try:
        player = BagPlayer(
            str(bag), lockstep=True, lockstep_nodes=(node_name,), topics=inputs, context=node.context,
            start_offset_s=offset_s, discovery_timeout_s=90.0, ack_timeout_s=60.0,
        )  # fmt: skip
        stats = player.run()
        report = subscriber_report(subscriber)
    finally:
        if subscriber.poll() is None:
            subscriber.kill()
            subscriber.communicate()
        code = launch.stop()
    assert stats.acks_missing == 0, stats
    assert code == 0, launch.output
    for topic, msg_type, frame in outputs:
        entry = report["received"][topic]
        assert entry["type"] == msg_type and entry["count"] >= 1, entry
        if frame is not None:
            assert entry["frame_id"] == frame, entry
        if "PointCloud2" in msg_type:
            assert entry["width"] * entry["height"] > 0 and entry["point_step"] > 0, entry
        if msg_type.endswith("/Image"):
            assert entry["width"] * entry["height"] > 0 and entry["encoding"], entry
        if "MarkerArray" in msg_type:
            assert entry["markers"] >= 1, entry
        if msg_type.endswith("/Marker"):
            assert entry["marker_type"] == 11 and entry["points"] >= 3, entry  # TRIANGLE_LIST
    assert report["seafuse_modules"] == []
