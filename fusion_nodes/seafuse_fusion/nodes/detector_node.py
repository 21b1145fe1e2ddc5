"""RCF-Free radar-camera BEV detector node (thin: messages -> seafuse_fusion.detector -> messages).

Subscribes image_topic (/camera/image_raw: rgb8/bgr8; <image_topic>/compressed with image_transport
compressed) and radar_topic (/radar/points: x, y, z, doppler and the checkpoint's intensity field: rcs
for the simulator's network, magnitude for the Astyx one); pairs them by
stamp (|dt| <= pair_max_dt_s); publishes /detector/boxes (BevBoxArray), /detector/detections
(vision_msgs/Detection3DArray, the same boxes), /detector/markers (MarkerArray: boxes + class/score
labels) and, if publish_bev_image, /detector/bev_image.
An empty radar cloud, or no radar within radar_wait_s of an image, gives camera-only output
(BevBoxArray.camera_only, diagnostics key camera_only_frames). Rejected (counted, acked): NaN/Inf
radar points, clouds without the radar fields, zero-size or unsupported images, radar whose
stamp matches no pending image (stamp_mismatch).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CompressedImage, Image, PointCloud2
from visualization_msgs.msg import MarkerArray

from seafuse_common.config import require
from seafuse_common.stamps import StampPairer
from seafuse_fusion.detector.infer import Detector, resolve_checkpoint
from seafuse_fusion.nodes.box_msgs import boxes_to_detections, boxes_to_msg, markers_msg
from seafuse_ros.convert import (
    ConversionError,
    compressed_to_array,
    image_to_array,
    make_header,
    pointcloud2_to_array,
    time_to_ns,
)
from seafuse_ros.node import SeaFuseNode, run_node


@dataclass
class _Image:
    stamp_ns: int
    rgb: np.ndarray
    arrival_s: float
    """time.monotonic() at arrival (the radar_wait_s timeout is wall time)."""


@dataclass
class _Radar:
    stamp_ns: int
    points: np.ndarray


@dataclass
class DetectorNodeConfig:
    """Parameters of the detector node."""

    checkpoint: str = ""
    """Checkpoint (.pt): a path, or one relative to seafuse_fusion/detector/checkpoints/; empty = rcf_free.pt there."""
    score_threshold: float = 0.3
    """Minimum published box score."""
    radar_refine: bool = True
    """Move buoy box centres onto their radar returns after NMS (the checkpoint's post.radar_refine_*); false = off."""
    pair_max_dt_s: float = 0.05
    """Largest camera-radar stamp difference of a pair, seconds."""
    radar_wait_s: float = 0.3
    """Wall time an image waits for its radar frame before it is processed camera-only, seconds."""
    publish_bev_image: bool = False
    """Publish /detector/bev_image (BEV-Point raster with the boxes drawn)."""
    frame_id: str = "base_link"
    """Frame of the published boxes."""
    image_topic: str = "/camera/image_raw"
    """Camera images (sensor_msgs/Image; with image_transport compressed, CompressedImage on <image_topic>/compressed)."""
    radar_topic: str = "/radar/points"
    """Radar clouds (sensor_msgs/PointCloud2, frame radar)."""
    image_transport: Literal["raw", "compressed"] = "raw"
    """Camera input: raw (sensor_msgs/Image) or compressed (JPEG/PNG, the image_transport convention)."""
    threads: int = 2
    """torch intra-op threads, >= 1 (the shipped detector.yaml sets 1 beside the other nodes)."""

    def validate(self) -> None:
        require(0.0 <= self.score_threshold <= 1.0, "score_threshold must be in [0, 1]")
        require(self.pair_max_dt_s >= 0.0, "pair_max_dt_s must be >= 0")
        require(self.radar_wait_s > 0.0, "radar_wait_s must be > 0")
        require(self.threads >= 1, "threads must be >= 1")
        require(self.image_transport in ("raw", "compressed"), "image_transport must be raw or compressed")
        require(self.image_topic.startswith("/") and self.radar_topic.startswith("/"), "topics must be absolute")


class DetectorNode(SeaFuseNode):
    NODE_NAME = "bev_detector"
    CONFIG = DetectorNodeConfig

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME, config_cls=self.CONFIG)
        import torch

        torch.set_num_threads(self.config.threads)
        path = resolve_checkpoint(self.config.checkpoint)
        post = {"score_threshold": self.config.score_threshold}
        if not self.config.radar_refine:
            post["radar_refine_classes"] = ()
        self.detector = Detector.from_checkpoint(path, post=post)
        self.radar_fields = ("x", "y", "z", "doppler", self.detector.cfg.encoder.intensity_field)
        self.get_logger().info(f"loaded detector checkpoint {path} (radar fields {', '.join(self.radar_fields)})")
        # Stream 0 images, stream 1 radar clouds; one of each waits (a newer image retires the older).
        self.pairer: StampPairer = StampPairer(tolerance_s=self.config.pair_max_dt_s, queue=1,
                                               stale_s=self.config.pair_max_dt_s)  # fmt: skip
        self.camera_only_frames = 0
        self.pub_boxes = self.create_publisher(_box_array_type(), "/detector/boxes", 10)
        self.pub_markers = self.create_publisher(MarkerArray, "/detector/markers", 10)
        self.pub_detections = self.create_publisher(_detection_array_type(), "/detector/detections", 10)
        self.pub_bev = self.create_publisher(Image, "/detector/bev_image", 2) if self.config.publish_bev_image else None
        compressed = self.config.image_transport == "compressed"
        self.image_topic = self.config.image_topic + ("/compressed" if compressed else "")
        image_type = CompressedImage if compressed else Image
        self.create_subscription(image_type, self.image_topic, self.on_image, qos_profile_sensor_data)
        self.create_subscription(PointCloud2, self.config.radar_topic, self.on_radar, qos_profile_sensor_data)
        self.create_timer(0.05, self.on_timer)

    def on_time_jump(self, topic: str, stamp_ns: int) -> None:
        self.pairer.reset()

    # -- inputs ----------------------------------------------------------------------------------
    def on_image(self, msg) -> None:
        topic, stamp = self.image_topic, time_to_ns(msg.header.stamp)
        self.diag.received(topic)
        t0 = time.perf_counter()
        try:
            rgb, encoding = self._decode(msg)
        except ConversionError as exc:
            return self.reject(topic, "bad_image", str(exc), stamp_ns=stamp)
        if encoding not in ("rgb8", "bgr8") or rgb.ndim != 3:
            return self.reject(topic, "bad_encoding", f"need rgb8/bgr8, got {encoding}", stamp_ns=stamp)
        rgb = rgb[:, :, ::-1] if encoding == "bgr8" else rgb
        self.diag.timing("decode", time.perf_counter() - t0)
        self.diag.accepted(topic, 0.0)
        self.pair(0, _Image(stamp, np.ascontiguousarray(rgb), time.monotonic()))
        if self.input_stale(self.config.radar_topic):  # silent radar: camera-only now, no radar_wait_s
            self.process_camera_only(self.pairer.take(0))
        self.ack(topic, stamp)

    def _decode(self, msg) -> tuple[np.ndarray, str]:
        """(pixels, encoding) of an Image, or of a CompressedImage (OpenCV decodes colour as bgr8, a JPEG
        at the smallest scale that covers the network input)."""
        if isinstance(msg, CompressedImage):
            model = self.detector.cfg.model
            pixels = compressed_to_array(msg, min_size=(model.image_width, model.image_height))
            return pixels, "bgr8" if pixels.ndim == 3 and pixels.shape[2] == 3 else f"{pixels.ndim}-d {pixels.dtype}"
        return image_to_array(msg), msg.encoding

    def on_radar(self, msg: PointCloud2) -> None:
        topic, stamp = self.config.radar_topic, time_to_ns(msg.header.stamp)
        self.diag.received(topic)
        try:
            cloud = pointcloud2_to_array(msg)
        except ConversionError as exc:
            return self.reject(topic, "bad_cloud", str(exc), stamp_ns=stamp)
        missing = [f for f in self.radar_fields if f not in (cloud.dtype.names or ())]
        if missing:
            return self.reject(topic, "missing_fields", f"radar cloud lacks {missing}", stamp_ns=stamp)
        points = np.stack([cloud[f].astype(np.float32) for f in self.radar_fields], axis=1)
        if not np.isfinite(points).all():
            return self.reject(
                topic, "nan_points", f"{int((~np.isfinite(points)).any(1).sum())} non-finite points", stamp_ns=stamp
            )
        waiting = self.pairer.waiting(0)
        if waiting and abs(stamp - waiting[-1].stamp_ns) > self.config.pair_max_dt_s * 1e9:
            dt = (stamp - waiting[-1].stamp_ns) / 1e9
            return self.reject(topic, "stamp_mismatch", f"radar {dt:+.3f} s from the pending image", stamp_ns=stamp)
        self.diag.accepted(topic, 0.0)
        self.pair(1, _Radar(stamp, points))
        self.ack(topic, stamp)

    def pair(self, stream: int, item) -> None:
        """Offer an image (stream 0) or a radar cloud (1) to the pairer; process what it hands back: images
        it retired unpaired camera-only (their radar never came), then the pair."""
        pair, dropped = self.pairer.push(stream, item)
        self.process_camera_only([d for d in dropped if isinstance(d, _Image)])
        if pair is not None:
            image, radar = pair
            self.process(image.stamp_ns, image.rgb, radar.points)

    def process_camera_only(self, images: list[_Image]) -> None:
        for image in images:
            self.process(image.stamp_ns, image.rgb, None)

    def on_timer(self) -> None:
        waiting = self.pairer.waiting(0)
        if waiting and time.monotonic() - waiting[0].arrival_s > self.config.radar_wait_s:
            self.process_camera_only(self.pairer.take(0))

    # -- core call and outputs -------------------------------------------------------------------
    def process(self, stamp_ns: int, rgb: np.ndarray, radar: np.ndarray | None) -> None:
        t0 = time.perf_counter()
        det = self.detector.detect(rgb, radar, keep_raster=self.pub_bev is not None)
        if det.camera_only:
            self.camera_only_frames += 1
            self.diag.set_value("camera_only_frames", self.camera_only_frames)
        self.diag.set_value("last_mode", "camera_only" if det.camera_only else "radar_camera")
        self.diag.set_value("last_ms", f"{1000 * (time.perf_counter() - t0):.1f}")
        self.diag.timing("inference", time.perf_counter() - t0)
        msg = boxes_to_msg(det.boxes, self.detector.cfg.classes, stamp_ns=stamp_ns, frame_id=self.config.frame_id,
                           camera_only=det.camera_only)  # fmt: skip
        self.publish_counted(self.pub_boxes, msg)
        self.publish_counted(self.pub_markers, markers_msg(msg))
        detections = boxes_to_detections(det.boxes, self.detector.cfg.classes, stamp_ns=stamp_ns,
                                         frame_id=self.config.frame_id)  # fmt: skip
        self.publish_counted(self.pub_detections, detections)
        if self.pub_bev is not None:
            self.publish_counted(self.pub_bev, self.bev_image(det, stamp_ns))

    def bev_image(self, det, stamp_ns: int) -> Image:
        from seafuse_fusion.detector.viz import draw_bev
        from seafuse_ros.convert import array_to_image

        img = draw_bev(det.bev_raster, det.boxes, self.detector.cfg)
        return array_to_image(img, encoding="rgb8", header=make_header(stamp_ns, self.config.frame_id))


def _detection_array_type():
    from vision_msgs.msg import Detection3DArray

    return Detection3DArray


def _box_array_type():
    from seafuse_msgs.msg import BevBoxArray

    return BevBoxArray


def main(args=None) -> int:
    return run_node(DetectorNode, args)


if __name__ == "__main__":
    sys.exit(main())
