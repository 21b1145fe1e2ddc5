"""detector_node as a separate process over real DDS: a valid camera + radar pair gives boxes and
markers, empty / missing radar gives camera-only output marked in diagnostics, bad input (NaN
radar points, zero-size image, stamp mismatch) is rejected and counted; a lockstep replay of the
shipped harbor bag is checked against its /gt/boxes."""

from __future__ import annotations

import contextlib
import signal

import cv2
import numpy as np
import pytest
from sensor_msgs.msg import CompressedImage, Image, PointCloud2
from visualization_msgs.msg import MarkerArray

from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.infer import save_checkpoint
from seafuse_fusion.detector.model import RCFFree
from seafuse_msgs.msg import BevBoxArray
from seafuse_ros.convert import array_to_image, array_to_pointcloud2, make_header, time_to_ns, xyz_to_cloud_array
from tests.helpers import ROOT, spin_until, start_process
from tests.node_harness import NodeHarness, play_lockstep

S = 1_000_000_000
# Shipped checkpoint on the shipped harbor bag (score >= 0.05): boat AP_BEV@0.5 measured 31.5 % with
# `seafuse detect eval bags/data/harbor`; asserted with margin. buoy/debris AP there is 0 (see docs/detector.md).
BOAT_AP_MIN = 20.0


def radar_msg(points: np.ndarray, stamp_ns: int) -> PointCloud2:
    p = np.asarray(points, np.float32).reshape(-1, 5)
    cloud = xyz_to_cloud_array(p[:, :3], doppler=p[:, 3], rcs=p[:, 4])
    return array_to_pointcloud2(cloud, header=make_header(stamp_ns, "radar"))


def image_msg(stamp_ns: int, shape=(240, 320, 3)) -> Image:
    rng = np.random.default_rng(stamp_ns % 1000)
    return array_to_image(
        rng.integers(0, 255, shape, dtype=np.uint8), encoding="rgb8", header=make_header(stamp_ns, "camera_optical")
    )


def detector_harness(node, executor) -> NodeHarness:
    harness = NodeHarness(
        node, executor, node_name="bev_detector",
        inputs={"/camera/image_raw": Image, "/radar/points": PointCloud2},
        outputs={"/detector/boxes": BevBoxArray, "/detector/markers": MarkerArray},
    )  # fmt: skip
    harness.wait_ready(90.0)
    return harness


@contextlib.contextmanager
def untrained_detector(tmp_path, node, executor, *, radar_wait_s: float):
    """A detector_node subprocess on an untrained checkpoint (score threshold 0, 1 thread, diagnostics every
    0.2 s) and its harness; the node must exit cleanly on SIGINT."""
    ckpt = tmp_path / "untrained.pt"
    save_checkpoint(ckpt, RCFFree(DetectorConfig()), DetectorConfig())
    params = [f"checkpoint:={ckpt}", "score_threshold:=0.0", "node.diagnostics_period_s:=0.2", "threads:=1",
              f"radar_wait_s:={radar_wait_s}"]  # fmt: skip
    proc = start_process(["detector_node", "--ros-args", *(a for p in params for a in ("-p", p))])
    try:
        yield detector_harness(node, executor)
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
        assert proc.returncode == 0, out


@pytest.fixture
def detector(tmp_path, ros_node):
    with untrained_detector(tmp_path, *ros_node, radar_wait_s=0.5) as harness:
        yield harness


def test_pairs_degrades_and_rejects(detector):
    h = detector
    pts = [[20.0, 1.0, 0.5, 1.0, 5.0], [21.0, 1.5, 0.6, 1.0, 6.0], [35.0, -4.0, 0.2, -2.0, 3.0]]
    # A valid pair -> boxes (score threshold 0: the untrained net still yields max_boxes) + markers.
    assert h.send("/camera/image_raw", image_msg(1 * S)).accepted
    assert h.send("/radar/points", radar_msg(pts, 1 * S)).accepted
    msg = h.output_at("/detector/boxes", 1 * S)
    assert not msg.camera_only and len(msg.boxes) > 0 and msg.header.frame_id == "base_link"
    assert all(0.0 <= b.score <= 1.0 and b.label in DetectorConfig().classes for b in msg.boxes)
    assert spin_until(
        h.executor, lambda: any(len(m.markers) == 2 * len(msg.boxes) + 1 for m in h.received["/detector/markers"]), 10.0
    )
    # Empty radar cloud -> camera-only output, counted in diagnostics.
    h.send("/camera/image_raw", image_msg(2 * S))
    assert h.send("/radar/points", radar_msg(np.zeros((0, 5)), 2 * S)).accepted
    assert h.output_at("/detector/boxes", 2 * S).camera_only
    assert h.counter("camera_only_frames", "1")
    # NaN radar points -> rejected; the image then goes out camera-only after radar_wait_s.
    h.send("/camera/image_raw", image_msg(3 * S))
    assert not h.send("/radar/points", radar_msg([[np.nan, 0, 0, 0, 0], *pts], 3 * S)).accepted
    assert h.output_at("/detector/boxes", 3 * S).camera_only
    assert h.counter("in /radar/points rejected.nan_points", "1")
    # Stamp mismatch: radar 0.5 s away from the pending image -> rejected.
    h.send("/camera/image_raw", image_msg(4 * S))
    assert not h.send("/radar/points", radar_msg(pts, 4 * S + S // 2)).accepted
    assert h.counter("in /radar/points rejected.stamp_mismatch", "1")
    # Zero-size image -> rejected.
    empty = Image(header=make_header(5 * S, "camera_optical"), height=0, width=0, encoding="rgb8", step=0)
    assert not h.send("/camera/image_raw", empty).accepted
    assert h.counter("in /camera/image_raw rejected.bad_image", "1")
    assert h.counter("camera_only_frames", "3")


def test_topic_parameters_move_the_inputs(tmp_path, ros_node):
    """Another robot's topic names through image_topic / radar_topic (compressed transport): the node listens
    there and nowhere else."""
    ckpt = tmp_path / "untrained.pt"
    save_checkpoint(ckpt, RCFFree(DetectorConfig()), DetectorConfig())
    proc = start_process(["detector_node", "--ros-args", "-p", f"checkpoint:={ckpt}", "-p", "score_threshold:=0.0",
                          "-p", "threads:=1", "-p", "image_topic:=/zed/left/image_raw", "-p", "image_transport:=compressed",
                          "-p", "radar_topic:=/ars548/points", "-p", "node.diagnostics_period_s:=0.2"])  # fmt: skip
    try:
        h = NodeHarness(*ros_node, node_name="bev_detector",
                        inputs={"/zed/left/image_raw/compressed": CompressedImage, "/ars548/points": PointCloud2},
                        outputs={"/detector/boxes": BevBoxArray})  # fmt: skip
        h.wait_ready(90.0)
        rgb = np.random.default_rng(0).integers(0, 255, (240, 320, 3), dtype=np.uint8)
        jpeg = CompressedImage(header=make_header(S, "camera_optical"), format="jpeg",
                               data=cv2.imencode(".jpg", rgb)[1].tobytes())  # fmt: skip
        assert h.send("/zed/left/image_raw/compressed", jpeg).accepted
        assert h.send("/ars548/points", radar_msg([[20.0, 1.0, 0.5, 1.0, 5.0]], S)).accepted
        assert not h.output_at("/detector/boxes", S).camera_only
        node = ros_node[0]
        assert not node.get_subscriptions_info_by_topic("/radar/points") and spin_until(
            h.executor, lambda: bool(node.get_subscriptions_info_by_topic("/ars548/points")), 10.0
        )
        assert not node.get_subscriptions_info_by_topic("/camera/image_raw")
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
        assert proc.returncode == 0, out


HARBOR = ROOT / "bags" / "data" / "harbor"


def test_replay_harbor_bag_against_ground_truth(ros_node):
    if not (HARBOR / "metadata.yaml").is_file():
        pytest.skip("shipped harbor bag missing")
    from seafuse_bags.bagio import BagReader
    from seafuse_bags.ros.messages import deserialize
    from seafuse_fusion.detector.metrics import BevEvaluator
    from seafuse_fusion.nodes.box_msgs import msg_to_boxes

    node, executor = ros_node
    # Lockstep replay: a long radar wait, so a loaded machine cannot turn a frame camera-only.
    proc = start_process(["detector_node", "--ros-args", "-p", "node.diagnostics_period_s:=0.2", "-p", "threads:=1",
                          "-p", "score_threshold:=0.05", "-p", "radar_wait_s:=30.0"])  # fmt: skip
    try:
        h = detector_harness(node, executor)
        stats = play_lockstep(h, HARBOR, topics=["/camera/image_raw", "/radar/points"])
        assert stats.acks_missing == 0, stats
        gt = {}
        with BagReader(HARBOR) as reader:
            for m in reader.messages(["/gt/boxes"]):
                msg = deserialize(m.data, m.msgtype)
                gt[time_to_ns(msg.header.stamp)] = msg_to_boxes(msg)
        assert spin_until(executor, lambda: len(h.received["/detector/boxes"]) >= len(gt), 20.0), (
            len(h.received["/detector/boxes"]),
            len(gt),
        )
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    est = {time_to_ns(m.header.stamp): m for m in h.received["/detector/boxes"]}
    assert set(gt) <= set(est)
    assert not any(m.camera_only for m in est.values())
    cfg = DetectorConfig()
    ev = BevEvaluator(cfg.classes, cfg.grid, cfg.model.nominal_hfov_deg, miou_score=0.3)
    for stamp, g in gt.items():
        ev.add(msg_to_boxes(est[stamp]), g)
    res = ev.result()
    assert res["gt_per_class"]["boat"] > 0
    assert res["ap_per_class"]["boat"] >= BOAT_AP_MIN, res


# The Astyx network on frames 240-259 (validation frames) imported into a bag, node at score >= 0.05:
# car AP_BEV@0.5 41.9 % (`seafuse detect eval ... --format astyx --frames 240-259`); asserted with margin.
# The node's boxes equal the core's.
ASTYX_AP_MIN = 38.0


def test_replay_of_imported_astyx_frames_matches_the_core(ros_node, tmp_path):
    from seafuse_bags.ros.astyx_import import import_astyx
    from seafuse_fusion.detector.bagdata import read_bag_frames
    from seafuse_fusion.detector.evaluate import score
    from seafuse_fusion.detector.infer import ASTYX_CHECKPOINT, Detector
    from seafuse_fusion.nodes.box_msgs import msg_to_boxes
    from tests.helpers import real_data

    root = real_data("astyx_hires2019")
    if not ASTYX_CHECKPOINT.is_file():
        pytest.skip(f"{ASTYX_CHECKPOINT} not trained yet")
    bag = tmp_path / "astyx"
    assert import_astyx(root, bag, frames=list(range(240, 260)), compression=True).frames == 20
    node, executor = ros_node
    config = ROOT / "ros_ws" / "config"
    proc = start_process(["detector_node", "--ros-args", "--params-file", str(config / "detector.yaml"),
                          "--params-file", str(config / "detector_astyx.yaml"), "-p", "node.diagnostics_period_s:=0.2",
                          "-p", "score_threshold:=0.05", "-p", "radar_wait_s:=30.0"])  # fmt: skip
    try:
        # detector_astyx.yaml: the camera as the published JPEG (image_transport compressed)
        h = NodeHarness(node, executor, node_name="bev_detector",
                        inputs={"/camera/image_raw/compressed": CompressedImage, "/radar/points": PointCloud2},
                        outputs={"/detector/boxes": BevBoxArray})  # fmt: skip
        h.wait_ready(90.0)
        stats = play_lockstep(h, bag, topics=["/camera/image_raw/compressed", "/radar/points"])
        assert stats.acks_missing == 0, stats
        assert spin_until(executor, lambda: len(h.received["/detector/boxes"]) >= 20, 20.0)
        timed = ("time inference ms.p95", "time decode ms.p95")
        assert spin_until(executor, lambda: all(k in h.diag for k in timed), 10.0), h.diag
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    published = {time_to_ns(m.header.stamp): m for m in h.received["/detector/boxes"]}
    core = Detector.from_checkpoint(ASTYX_CHECKPOINT, post={"score_threshold": 0.05})
    size = (core.cfg.model.image_width, core.cfg.model.image_height)  # the node's JPEG decode scale
    frames = read_bag_frames(bag, classes=core.cfg.classes, intensity_field=core.cfg.encoder.intensity_field,
                             compressed_min_size=size)  # fmt: skip
    preds = []
    for f in frames:
        mine, theirs = core.detect(f["rgb"], f["radar"]).boxes, msg_to_boxes(published[f["stamp_ns"]])
        assert len(mine) == len(theirs) and not published[f["stamp_ns"]].camera_only
        np.testing.assert_allclose(theirs.centers, mine.centers, atol=1e-4)
        np.testing.assert_allclose(theirs.score, mine.score, atol=1e-5)
        preds.append(theirs)
    res = score(preds, frames, core.cfg)
    assert res["ap_bev50"]["car"] >= ASTYX_AP_MIN, res["ap_bev50"]
    assert set(res["ap_bev50_by_difficulty"]["car"]) == {"easy", "moderate", "hard"}
