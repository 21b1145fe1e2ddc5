"""Cross-modal matcher node: camera image vs LiDAR ambient image -> correspondences + homography.

Thin ROS layer over seafuse_fusion.matcher: convert Image -> numpy, pair by stamp (`StampPairer`), run
`publish.match_for_publication` (`FitTracker.match`: the previous pair's fits polished, `CrossModalPipeline.match`
when they fail its score tests or a search is due; a panorama gets the rig's projection at the range of the LiDAR
scan with the ambient image's stamp, panorama.py),
publish seafuse_msgs/Correspondences, seafuse_msgs/Homography and (when `publish_overlay`) an rgb8 overlay with
inliers in green.
"""

from __future__ import annotations

import sys
import time
from collections import deque
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image, PointCloud2

from seafuse_common.config import require
from seafuse_common.paths import config_file
from seafuse_common.profiles import UserParameters
from seafuse_common.stamps import StampPairer
from seafuse_fusion.matcher.frontend import PairingConfig, StampedImage, check_image, draw_overlay
from seafuse_fusion.matcher.geometry import FitStatus
from seafuse_fusion.matcher.matching_config import MatchingConfig, profile_values
from seafuse_fusion.matcher.panorama import PanoramaConfig, guess_from_sensors
from seafuse_fusion.matcher.pipeline import CrossModalPipeline
from seafuse_fusion.matcher.precision import precision_name
from seafuse_fusion.matcher.publish import PANORAMA_STATUS, match_for_publication
from seafuse_fusion.matcher.stages import format_stages
from seafuse_fusion.matcher.tracking import FitTracker, TrackingConfig
from seafuse_ros.convert import (
    ConversionError,
    array_to_image,
    image_to_array,
    make_header,
    ns_to_time,
    pointcloud2_to_array,
    time_to_ns,
    to_rgb,
    xyz_array,
)
from seafuse_ros.node import SeaFuseNode, run_node

CAMERA_ENCODINGS = ("rgb8", "bgr8", "mono8", "rgba8", "bgra8")
AMBIENT_ENCODINGS = ("mono16", "mono8", "16UC1")
STATUS_NAMES = {**{int(s): s.name.lower() for s in FitStatus}, PANORAMA_STATUS: "panorama"}
"""/diagnostics `last_status` per seafuse_msgs/Homography status."""


@dataclass
class MatcherNodeConfig:
    """Configuration of the cross-modal matcher node: USER_PARAMETERS are its ROS parameters, a profile sets the rest."""

    USER_PARAMETERS: ClassVar[UserParameters] = UserParameters(
        names=(
            "camera_topic", "ambient_topic", "lidar_topic", "publish_overlay", "matching.checkpoint", "matching.threads",
            "tracking.enabled", "pairing.tolerance_s", "panorama.enabled", "panorama.camera_azimuth_deg",
            "panorama.camera_elevation_deg", "panorama.camera_hfov_deg", "panorama.rows_elevation_deg", "sensors_file",
        ),
        load=profile_values,
        section="matching",
    )  # fmt: skip

    camera_topic: str = "/camera/image_raw"
    """Camera image input (image 0)."""
    ambient_topic: str = "/lidar/ambient"
    """LiDAR ambient image input (image 1)."""
    lidar_topic: str = "/lidar/points"
    """LiDAR scan input (PointCloud2, the ambient image's frame): a panorama's range; empty = projected at infinity."""
    publish_overlay: bool = False
    """Publish /matcher/overlay (side-by-side matches, inliers green)."""
    saturated_fraction: float = 0.5
    """Reject an image when more than this fraction of its pixels is at the dtype's maximum."""
    profile: str = ""
    """Profile of the other fields over the defaults: budget, paper000 (matcher/profiles) or a YAML path; empty = none."""
    sensors_file: str = ""
    """Rig description (sensors.yaml): the panorama's camera guess from its camera and lidar entries; empty = panorama.*."""
    matching: MatchingConfig = field(default_factory=MatchingConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    pairing: PairingConfig = field(default_factory=PairingConfig)
    panorama: PanoramaConfig = field(default_factory=PanoramaConfig)

    def validate(self) -> None:
        require(0 < self.saturated_fraction <= 1, "saturated_fraction must be in (0, 1]")
        require(
            not self.tracking.enabled or self.matching.polish.enabled, "tracking.enabled needs matching.polish.enabled"
        )


class MatcherNode(SeaFuseNode):
    NODE_NAME = "cross_modal_matcher"
    CONFIG = MatcherNodeConfig

    def __init__(self, **kwargs) -> None:
        super().__init__(self.NODE_NAME, config_cls=self.CONFIG, **kwargs)
        cfg: MatcherNodeConfig = self.config
        self.pipeline = CrossModalPipeline(cfg.matching)
        precision = precision_name(self.pipeline.dense_dtype)
        self.get_logger().info(
            f"dense backbone precision: {precision} (matching.dense.precision {cfg.matching.dense.precision})"
        )
        self.diag.set_value("dense_precision", precision)
        self.tracker = FitTracker(self.pipeline, cfg.tracking)
        self.panorama = cfg.panorama
        if cfg.sensors_file:  # a bad file is invalid parameters (exit 2), as for the ICP node and the trainer
            self.panorama = guess_from_sensors(cfg.panorama, config_file(cfg.sensors_file))
            self.get_logger().info(f"panorama camera guess from {cfg.sensors_file}: {self.panorama}")
        self._pair_counts = {"tracked": 0, "searched": 0}
        pairing = cfg.pairing
        self._unpaired = 0
        self.pairs = StampPairer(tolerance_s=pairing.tolerance_s, queue=pairing.queue, stale_s=pairing.stale_s)
        from seafuse_msgs.msg import Correspondences, Homography

        self._corr_type, self._hom_type = Correspondences, Homography
        self.corr_pub = self.create_publisher(Correspondences, "/matcher/correspondences", 10)
        self.hom_pub = self.create_publisher(Homography, "/matcher/homography", 10)
        self.overlay_pub = self.create_publisher(Image, "/matcher/overlay", 2) if cfg.publish_overlay else None
        self.create_subscription(Image, cfg.camera_topic, lambda m: self._on_image(0, m), qos_profile_sensor_data)
        self.create_subscription(Image, cfg.ambient_topic, lambda m: self._on_image(1, m), qos_profile_sensor_data)
        self._scans: deque[tuple[int, str, np.ndarray]] = deque(maxlen=8)  # (stamp ns, frame, xyz [M x 3])
        self._unranged = 0
        if cfg.lidar_topic and self.panorama.enabled:
            self.create_subscription(PointCloud2, cfg.lidar_topic, self._on_scan, qos_profile_sensor_data)

    def _on_scan(self, msg: PointCloud2) -> None:
        topic, stamp_ns = self.config.lidar_topic, time_to_ns(msg.header.stamp)
        self.diag.received(topic)
        try:
            xyz = xyz_array(pointcloud2_to_array(msg), drop_invalid=False)
        except ConversionError as exc:
            self.reject(topic, "bad_cloud", str(exc), stamp_ns=stamp_ns)
            return
        if not len(xyz) or not np.isfinite(xyz).all():
            self.reject(topic, "bad_points", f"{len(xyz)} points, not all finite", stamp_ns=stamp_ns)
            return
        self._scans.append((stamp_ns, msg.header.frame_id, xyz))
        self.diag.accepted(topic, 0.0)
        self.ack(topic, stamp_ns)

    def _scan_of(self, amb: StampedImage) -> np.ndarray | None:
        """The LiDAR scan of a panorama: the one in its frame nearest its stamp, within the pairing tolerance."""
        tolerance_ns = self.config.pairing.tolerance_s * 1e9
        near = [(abs(s - amb.stamp_ns), xyz) for s, frame, xyz in self._scans if frame == amb.frame_id]
        best = min(near, key=lambda item: item[0], default=None)
        return best[1] if best is not None and best[0] <= tolerance_ns else None

    def on_time_jump(self, topic: str, stamp_ns: int) -> None:
        self.pairs.reset()
        self.tracker.reset()  # a replay restarted or the clock jumped: the next pair is searched in full

    def _decode(self, stream: int, msg: Image, topic: str, stamp_ns: int) -> np.ndarray | None:
        allowed = CAMERA_ENCODINGS if stream == 0 else AMBIENT_ENCODINGS
        if msg.encoding not in allowed:
            self.reject(topic, "wrong_encoding", f"{msg.encoding!r} not in {allowed}", stamp_ns=stamp_ns)
            return None
        try:
            array = image_to_array(msg)
            if stream == 0:
                array = to_rgb(array, msg.encoding)
        except ConversionError as exc:
            self.reject(topic, "size_mismatch", str(exc), stamp_ns=stamp_ns)
            return None
        reason = check_image(array, saturated_fraction=self.config.saturated_fraction)
        if reason is not None:
            self.reject(topic, reason, f"{msg.width}x{msg.height} {msg.encoding}", stamp_ns=stamp_ns)
            return None
        return array

    def _on_image(self, stream: int, msg: Image) -> None:
        topic = self.config.camera_topic if stream == 0 else self.config.ambient_topic
        stamp_ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        self.diag.received(topic)
        start = time.monotonic()
        array = self._decode(stream, msg, topic, stamp_ns)
        if array is None:
            return
        pair, dropped = self.pairs.push(stream, StampedImage(stamp_ns, topic, array, msg.header.frame_id))
        if dropped:  # images whose partner never came (a silent input shows in its age): not bad input
            self._unpaired += len(dropped)
            self.diag.set_value("unpaired_dropped", self._unpaired)
        if pair is not None:
            self._process(*pair)
        self.diag.accepted(topic, time.monotonic() - start)
        self.ack(topic, stamp_ns)

    def _process(self, cam: StampedImage, amb: StampedImage) -> None:
        scan = None
        if self.panorama.is_panoramic(amb.image.shape):
            scan = self._scan_of(amb)
            self._unranged += scan is None
            self.diag.set_value("panorama_unranged", self._unranged)  # panoramas projected at infinity: no scan
        out = match_for_publication(self.tracker, cam.image, amb.image, self.panorama, lidar_points=scan)
        res = out.result
        header = make_header(cam.stamp_ns, cam.frame_id)
        corr = self._corr_type(
            header=header, stamp_1=ns_to_time(amb.stamp_ns), frame_id_1=amb.frame_id,
            width_0=cam.image.shape[1], height_0=cam.image.shape[0],
            width_1=amb.image.shape[1], height_1=amb.image.shape[0],
            keypoints_0=out.kpts0.reshape(-1).tolist(), keypoints_1=out.kpts1.reshape(-1).tolist(),
            scores=out.scores.tolist(), inliers=out.inliers.tolist(),
        )  # fmt: skip
        fit = res.homography
        H = out.H if out.H is not None else np.zeros((3, 3))
        hom = self._hom_type(
            header=header, stamp_1=ns_to_time(amb.stamp_ns), frame_id_1=amb.frame_id, status=out.status,
            h=[float(v) for v in H.reshape(-1)], num_matches=fit.num_matches, num_inliers=fit.num_inliers,
            inlier_ratio=float(fit.inlier_ratio), reprojection_rmse_px=float(fit.reprojection_rmse_px),
        )  # fmt: skip
        self.publish_counted(self.corr_pub, corr)
        self.publish_counted(self.hom_pub, hom)
        self.diag.set_value("last_status", STATUS_NAMES[out.status])
        self.diag.set_value("last_match_ms", f"{out.ms:.1f}")  # the tracked polish plus any search
        self.diag.set_value("last_stage_ms", format_stages(out.stage_ms))  # where that time went
        self.diag.set_value("last_verify_score", f"{res.verify_score:.3f}")  # dense CFOG score of the fit, [-1, 1]
        self.diag.set_value("last_rotation_deg", f"{res.rotation_deg:g}")
        self.diag.set_value("last_source", res.source)  # match source of the published fit
        self.diag.set_value("last_model", res.model)  # similarity or homography (8-DOF stage kept)
        for outcome, count in self.pipeline.homography_counts.counts.items():
            self.diag.set_value(f"homography_{outcome}", count)  # 8-DOF stage outcomes; degenerate = fallbacks
        self._pair_counts["searched" if out.searched else "tracked"] += 1
        self.diag.set_value("pairs_tracked", self._pair_counts["tracked"])  # published without a search
        self.diag.set_value("pairs_searched", self._pair_counts["searched"])
        self.diag.timing("inference", out.ms / 1000.0)
        if self.overlay_pub is not None:  # the ambient image as matched (a panorama's view)
            canvas = draw_overlay(cam.image, out.image1, out.kpts0, out.kpts1_matched, out.inliers)
            self.publish_counted(self.overlay_pub, array_to_image(canvas, encoding="rgb8", header=header))


def main(args=None) -> int:
    return run_node(MatcherNode, args)


if __name__ == "__main__":
    sys.exit(main())
