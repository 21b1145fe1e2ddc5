"""`seafuse bag import astyx DIR -o BAG [--frames A-B]`: Astyx HiRes2019 frames -> a SeaFuse bag.

Per frame, stamped at a steady `rate_hz` (the published frames carry no time stamps and are not
consecutive sensor cycles), header stamp = log time:
- /camera/image_raw (sensor_msgs/Image rgb8, 2048 x 618, frame camera_optical), the same image as
  published, JPEG bytes unchanged, on /camera/image_raw/compressed (sensor_msgs/CompressedImage:
  a tenth of the size, what a camera driver sends over a network) and /camera/camera_info (the
  published K; no distortion is published: plumb_bob zeros);
- /radar/points (sensor_msgs/PointCloud2, frame radar): x, y, z (float32, m), doppler (float32, m/s:
  V_r as published, not ego-motion compensated), magnitude (float32: the published Mag, an
  uncalibrated return level, not an RCS in dBsm; the detector's raster reads it where the
  simulator's network reads rcs: encoder.intensity_field);
- /gt/boxes (seafuse_msgs/BevBoxArray, frame base_link = the radar frame): every labelled object,
  label = the published class in lower case ("car", "truck", ...).
Beside the bag: sensors.yaml (`source: astyx_hires2019`; base_link -> camera_optical from
T_to_ref_COS, base_link -> radar the identity, the camera intrinsics) and gt_occlusion.json
(`{stamp_ns: [occlusion per /gt/boxes box]}`, for the per-difficulty scores).

A frame with a missing or unreadable file is skipped and counted; its error names the file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from geometry_msgs.msg import Point, Vector3
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import CompressedImage

from seafuse_bags.astyx import AstyxError, AstyxFrame, frame_files, frame_numbers, read_frame
from seafuse_bags.bagio import BagError, BagWriter
from seafuse_bags.ros.bag_qos import to_bag_qos
from seafuse_bags.ros.messages import serialize, type_name
from seafuse_bags.ros.sim_writer import FRAME_BASE, FRAME_CAMERA, FRAME_RADAR
from seafuse_ros.convert import (
    CameraIntrinsics,
    array_to_image,
    array_to_pointcloud2,
    intrinsics_to_camera_info,
    make_header,
)

LABELS = ("car", "truck", "bus", "person", "cyclist", "motorcyclist", "trailer", "towed_object")
"""class_id of a /gt/boxes box = its label's index here (published class names, lower case)."""
START_NS = 1_000_000_000_000
"""Stamp of the first imported frame (1000 s), ns."""


@dataclass
class AstyxImportResult:
    """What `import_astyx` wrote."""

    path: Path
    frames: int = 0
    skipped: list[str] = field(default_factory=list)
    """One message per skipped frame (it names the file)."""


def radar_cloud(points: np.ndarray) -> np.ndarray:
    """[N x 5] Astyx radar points -> structured array with fields x, y, z, doppler, magnitude (float32)."""
    dtype = np.dtype([(name, np.float32) for name in ("x", "y", "z", "doppler", "magnitude")])
    cloud = np.empty(len(points), dtype)
    for i, name in enumerate(dtype.names):
        cloud[name] = points[:, i]
    return cloud


def box_label(classname: str) -> str:
    return classname.strip().lower().replace(" ", "_")


def boxes_msg(frame: AstyxFrame, stamp_ns: int):
    from seafuse_msgs.msg import BevBox, BevBoxArray

    msg = BevBoxArray(header=make_header(stamp_ns, FRAME_BASE), camera_only=False)
    for row, name in zip(frame.boxes.astype(np.float64), frame.classnames):
        label = box_label(name)
        msg.boxes.append(
            BevBox(
                center=Point(x=row[0], y=row[1], z=row[2]),
                size=Vector3(x=row[3], y=row[4], z=row[5]),
                yaw=float(row[6]),
                velocity=Vector3(),
                class_id=LABELS.index(label) if label in LABELS else 65535,
                label=label,
                score=1.0,
            )
        )
    return msg


def frame_messages(frame: AstyxFrame, stamp_ns: int, jpeg: bytes) -> list[tuple[str, object]]:
    """(topic, message) pairs of one frame (see the module docstring); jpeg: its image file's bytes."""
    h, w = frame.rgb.shape[:2]
    k = frame.camera_k
    intrinsics = CameraIntrinsics(width=w, height=h, fx=k[0, 0], fy=k[1, 1], cx=k[0, 2], cy=k[1, 2])
    camera_header = make_header(stamp_ns, FRAME_CAMERA)
    return [
        ("/camera/image_raw", array_to_image(frame.rgb, encoding="rgb8", header=camera_header)),
        ("/camera/image_raw/compressed", CompressedImage(header=camera_header, format="jpeg", data=jpeg)),
        ("/camera/camera_info", intrinsics_to_camera_info(intrinsics, header=camera_header)),
        (
            "/radar/points",
            array_to_pointcloud2(radar_cloud(frame.radar), header=make_header(stamp_ns, FRAME_RADAR), is_dense=True),
        ),
        ("/gt/boxes", boxes_msg(frame, stamp_ns)),
    ]


def sensors_doc(frame: AstyxFrame, *, rate_hz: float, frames: list[int]) -> dict:
    """sensors.yaml: the rig as the data set publishes it (its calibration is the same in every frame)."""
    h, w = frame.rgb.shape[:2]
    return {
        "source": "astyx_hires2019",
        "licence": "CC BY-NC-SA 4.0 (Astyx GmbH): evaluation and research only",
        "rate_hz": rate_hz,
        "frames_imported": f"{frames[0]}-{frames[-1]}" if frames else "",
        "frames": {
            "camera": {
                "frame_id": FRAME_CAMERA,
                "base_link_to_sensor": frame.ext_camera.tolist(),
                "intrinsics": {"width": w, "height": h, "k": frame.camera_k.tolist()},
            },
            "radar": {"frame_id": FRAME_RADAR, "base_link_to_sensor": np.eye(4).tolist()},
        },
    }


def import_astyx(
    source: str | Path,
    output: str | Path,
    *,
    frames: list[int] | None = None,
    rate_hz: float = 5.0,
    compression: bool = False,
    log=print,
) -> AstyxImportResult:
    """Convert Astyx frames (default: every frame with a radar file) into a bag at `output`.

    Raises:
        BagError: `source` is not an Astyx folder, `rate_hz` is not positive, or no frame could be read.
    """
    if rate_hz <= 0:
        raise BagError(f"rate {rate_hz} Hz must be > 0")
    try:
        indices = frame_numbers(source) if frames is None else frames
    except AstyxError as exc:
        raise BagError(str(exc)) from None
    result = AstyxImportResult(Path(output))
    sensor_qos, gt_qos = [to_bag_qos(qos_profile_sensor_data)], [to_bag_qos(QoSProfile(depth=10))]
    occlusion: dict[str, list[int]] = {}
    first, imported = None, []
    with BagWriter(output, compression=compression) as bag:
        for index in indices:
            try:
                frame = read_frame(source, index)
            except AstyxError as exc:
                result.skipped.append(str(exc))
                log(f"seafuse bag import: skipped {exc}")
                continue
            stamp = START_NS + round(result.frames * 1e9 / rate_hz)
            jpeg = frame_files(source, index)[2].read_bytes()
            for topic, msg in frame_messages(frame, stamp, jpeg):
                name = type_name(msg)
                bag.add_topic(topic, name, qos=gt_qos if topic.startswith("/gt/") else sensor_qos)
                bag.write(topic, name, stamp, serialize(msg))
            occlusion[str(stamp)] = frame.occlusion.tolist()
            first = first or frame
            imported.append(index)
            result.frames += 1
    if first is None:
        raise BagError(f"no frame of {source} could be read ({len(result.skipped)} skipped)")
    out = Path(output)
    (out / "sensors.yaml").write_text(
        yaml.safe_dump(sensors_doc(first, rate_hz=rate_hz, frames=imported), sort_keys=False, default_flow_style=None)
    )
    (out / "gt_occlusion.json").write_text(json.dumps(occlusion))
    return result
