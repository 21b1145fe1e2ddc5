"""The trainer node over real DDS: bad input is skipped and counted; a lockstep replay of the
shipped tidal_flat bag trains it (held-out PSNR well above the untrained field) and it publishes a cloud and a mesh."""

from __future__ import annotations

import signal
import threading
from pathlib import Path

import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from visualization_msgs.msg import Marker

from seafuse_msgs.msg import ProcessedAck, ReconStatus
from seafuse_ros.convert import CameraIntrinsics, array_to_image, intrinsics_to_camera_info, make_header
from seafuse_ros.node import ACK_QOS
from tests.helpers import ROOT, spin_until, start_process

BAG = ROOT / "bags" / "data" / "tidal_flat"
SMALL_PROFILE = Path(__file__).with_name("small_profile.yaml")
SMALL = {"profile": str(SMALL_PROFILE), "recon.threads": 1}


def node_args(params: dict) -> list[str]:
    args = ["recon_trainer", "--ros-args"]
    for k, v in params.items():
        value = str(v).lower() if isinstance(v, bool) else str(v)
        args += ["-p", f"{k}:={value}"]
    return args


def stop(proc) -> str:
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out[-4000:]
    assert "Traceback" not in out, out[-4000:]
    return out


def test_bad_input_is_skipped_and_counted(ros_node, tmp_path):
    node, executor = ros_node
    acks, status = [], []
    node.create_subscription(ProcessedAck, "/seafuse/ack", acks.append, ACK_QOS)
    node.create_subscription(ReconStatus, "/recon/status", status.append, 10)
    img_pub = node.create_publisher(Image, "/camera/image_raw", 10)
    info_pub = node.create_publisher(CameraInfo, "/camera/camera_info", 10)
    params = {**SMALL, "status_period_s": 0.2, "node.diagnostics_period_s": 0.5, "output_dir": str(tmp_path)}
    proc = start_process(node_args(params))
    try:
        assert spin_until(executor, lambda: bool(status) and img_pub.get_subscription_count() > 0, 30.0)
        rgb = (np.random.default_rng(0).random((12, 16, 3)) * 255).astype(np.uint8)
        img_pub.publish(array_to_image(rgb, encoding="rgb8", header=make_header(1_000_000_000, "camera_optical")))
        assert spin_until(executor, lambda: len(acks) >= 1, 10.0)
        depth = np.ones((12, 16), np.float32)
        img_pub.publish(array_to_image(depth, encoding="32FC1", header=make_header(2_000_000_000, "camera_optical")))
        assert spin_until(executor, lambda: len(acks) >= 2, 10.0)
        intr = CameraIntrinsics(width=16, height=12, fx=10.0, fy=10.0, cx=8.0, cy=6.0)
        info_pub.publish(intrinsics_to_camera_info(intr, header=make_header(3_000_000_000, "camera_optical")))
        assert spin_until(executor, lambda: len(acks) >= 3, 10.0)
        img_pub.publish(array_to_image(rgb, encoding="rgb8", header=make_header(3_000_000_000, "camera_optical")))
        assert spin_until(executor, lambda: len(acks) >= 4, 10.0)
        img_pub.publish(array_to_image(rgb, encoding="rgb8", header=make_header(5_000_000_000, "camera_optical")))
        assert spin_until(executor, lambda: len(acks) >= 5, 10.0)
        n = len(status)
        assert spin_until(executor, lambda: len(status) > n + 1, 10.0)
    finally:
        out = stop(proc)
    by_topic = [(a.topic, a.accepted) for a in acks]
    # Images are queued for their CameraInfo / pose (acked as handled); the wrong encoding is not.
    assert by_topic == [
        ("/camera/image_raw", True),  # queued: no CameraInfo -> rejected when the info comes 2 s later
        ("/camera/image_raw", False),  # wrong encoding
        ("/camera/camera_info", True),
        ("/camera/image_raw", True),  # queued: no pose -> rejected when a newer image arrives
        ("/camera/image_raw", True),
    ]
    assert status[-1].frames_received == 4 and status[-1].frames_rejected == 3, status[-1]
    for reason in ("missing_camera_info", "wrong_encoding", "no_pose"):
        assert reason in out


def scene_aabb() -> str:
    """The scene box from the bag's LiDAR (a moving platform would set it from its mission area)."""
    from seafuse_recon.data import scene_box
    from seafuse_recon.ros.bag_data import load_bag

    train, _ = load_bag(BAG, ambient=False)
    return "[" + ",".join(repr(float(v)) for v in scene_box(train).reshape(-1)) + "]"


@pytest.mark.skipif(not (BAG / "metadata.yaml").is_file(), reason="shipped tidal_flat bag missing")
def test_lockstep_replay_of_tidal_flat_trains_and_publishes(ros_node, tmp_path):
    from seafuse_bags.ros.player import BagPlayer

    node, executor = ros_node
    status, clouds, meshes, previews = [], [], [], []
    node.create_subscription(ReconStatus, "/recon/status", status.append, 50)
    node.create_subscription(PointCloud2, "/recon/cloud", clouds.append, 5)
    node.create_subscription(Marker, "/recon/mesh", meshes.append, 5)
    node.create_subscription(Image, "/recon/preview/image", previews.append, 5)
    profile = tmp_path / "profile.yaml"
    profile.write_text(SMALL_PROFILE.read_text() + "frames.holdout_every: 6\n")
    params = {**SMALL, "profile": str(profile), "steps_per_keyframe": 5, "pose_topic": "/gt/camera/pose",
              "sensors_file": str(BAG / "sensors.yaml"), "status_period_s": 0.5, "preview_period_s": 4.0, "export_period_s": 10.0,
              "aabb": scene_aabb(), "output_dir": str(tmp_path)}  # fmt: skip
    proc = start_process(node_args(params))
    topics = ["/camera/image_raw", "/camera/camera_info", "/gt/camera/pose", "/lidar/points"]
    player = BagPlayer(BAG, lockstep=True, lockstep_nodes=("/recon_trainer",), topics=topics,
                       context=node.context, discovery_timeout_s=30.0, ack_timeout_s=60.0)  # fmt: skip
    result = {}
    thread = threading.Thread(target=lambda: result.setdefault("stats", player.run()), daemon=True)
    try:
        assert spin_until(executor, lambda: bool(status), 30.0), "trainer did not start"
        thread.start()
        assert spin_until(executor, lambda: not thread.is_alive(), 180.0), "replay did not finish"
        ok = spin_until(executor, lambda: bool(clouds) and bool(meshes), 30.0)
        assert ok, (status[-1] if status else None, result, stop(proc)[-3000:])
        # The held-out PSNR is measured by the preview render (every 4 s) and repeated by each status until the
        # next one: wait for a preview after the replay's last step, then for the status that reports it.
        seen = len(previews)
        assert spin_until(executor, lambda: len(previews) > seen, 10.0), "no preview after the replay"
        reported = len(status)
        assert spin_until(executor, lambda: len(status) > reported, 5.0)
    finally:
        stop(proc)
    stats = result["stats"]
    assert stats.acks_missing == 0 and stats.sent > 0
    heldout = [s.heldout_psnr for s in status if np.isfinite(s.heldout_psnr)]
    # Earlier evaluations run when the wall clock says, on whichever view was held out last; the final one
    # follows the replay's fixed number of lockstep steps (21.1 dB measured; the untrained field scores 16.2).
    assert heldout and heldout[-1] > 20.5, heldout
    last = status[-1]
    assert last.iteration > 0 and last.num_keyframes >= 10 and last.rss_bytes > 0 and last.buffer_bytes > 0
    assert clouds[-1].width > 100
    assert meshes[-1].type == Marker.TRIANGLE_LIST and len(meshes[-1].points) % 3 == 0 and meshes[-1].points
