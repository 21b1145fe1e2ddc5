"""Simulator frames -> ROS 2 messages -> rosbag2/MCAP bag (plus scene_mesh.ply and sensors.yaml).

Topic names and frames follow docs/topics.md exactly. Every sensor of a frame carries the frame's
stamp; the bag log time equals the header stamp.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from geometry_msgs.msg import Point, PoseStamped, Twist, Vector3
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, qos_profile_sensor_data

from seafuse_bags.bagio import BagWriter
from seafuse_bags.ros.bag_qos import to_bag_qos
from seafuse_bags.ros.messages import serialize, type_name
from seafuse_bags.sim.frame import Frame
from seafuse_common.config import flatten
from seafuse_msgs.msg import BevBox, BevBoxArray, Homography
from seafuse_ros.convert import (
    CameraIntrinsics,
    array_to_image,
    array_to_pointcloud2,
    intrinsics_to_camera_info,
    make_header,
    matrix_to_pose,
    ns_to_time,
)

FRAME_MAP, FRAME_BASE, FRAME_CAMERA, FRAME_LIDAR, FRAME_RADAR = "map", "base_link", "camera_optical", "lidar", "radar"
SENSOR_TOPICS = {
    "/camera/image_raw",
    "/camera/camera_info",
    "/lidar/points",
    "/lidar/ambient",
    "/lidar/ambient/camera_info",
    "/radar/points",
    "/camera/pose",
    "/nav/odom",
}


def _intrinsics(k: np.ndarray, width: int, height: int) -> CameraIntrinsics:
    return CameraIntrinsics(width=width, height=height, fx=k[0, 0], fy=k[1, 1], cx=k[0, 2], cy=k[1, 2])


def _odom(pose: np.ndarray, velocity_map: np.ndarray, omega_body: np.ndarray, stamp_ns: int) -> Odometry:
    msg = Odometry()
    msg.header = make_header(stamp_ns, FRAME_MAP)
    msg.child_frame_id = FRAME_BASE
    msg.pose.pose = matrix_to_pose(pose)
    v = pose[:3, :3].T @ velocity_map  # REP-105: twist in the child frame
    w = np.asarray(omega_body, dtype=float)
    msg.twist.twist = Twist(
        linear=Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2])), angular=Vector3(x=w[0], y=w[1], z=w[2])
    )
    return msg


def _pose_stamped(pose: np.ndarray, stamp_ns: int) -> PoseStamped:
    return PoseStamped(header=make_header(stamp_ns, FRAME_MAP), pose=matrix_to_pose(pose))


def _boxes(frame: Frame) -> BevBoxArray:
    msg = BevBoxArray(header=make_header(frame.stamp_ns, FRAME_BASE), camera_only=False)
    for b in frame.boxes:
        c, s, v = (np.asarray(a, dtype=float) for a in (b.center, b.size, b.velocity))
        msg.boxes.append(
            BevBox(
                center=Point(x=c[0], y=c[1], z=c[2]),
                size=Vector3(x=s[0], y=s[1], z=s[2]),
                yaw=float(b.yaw),
                velocity=Vector3(x=v[0], y=v[1], z=v[2]),
                class_id=int(b.class_id),
                label=b.label,
                score=1.0,
            )
        )
    return msg


def _homography(h: np.ndarray, stamp_ns: int) -> Homography:
    msg = Homography(header=make_header(stamp_ns, FRAME_CAMERA), stamp_1=ns_to_time(stamp_ns), frame_id_1=FRAME_LIDAR)
    msg.status = Homography.STATUS_OK
    msg.h = (h / h[2, 2]).reshape(-1).astype(np.float64)
    return msg


def frame_messages(frame: Frame) -> list[tuple[str, object]]:
    """(topic, message) pairs of one simulator frame, per docs/topics.md."""
    ns = frame.stamp_ns
    out: list[tuple[str, object]] = [
        ("/nav/odom", _odom(frame.nav_pose, frame.base_velocity, frame.base_angular_velocity, ns)),
        ("/gt/odom", _odom(frame.base_pose, frame.base_velocity, frame.base_angular_velocity, ns)),
    ]
    if frame.rgb is not None:
        h, w = frame.rgb.shape[:2]
        out += [
            ("/camera/image_raw", array_to_image(frame.rgb, encoding="rgb8", header=make_header(ns, FRAME_CAMERA))),
            (
                "/camera/camera_info",
                intrinsics_to_camera_info(_intrinsics(frame.camera_k, w, h), header=make_header(ns, FRAME_CAMERA)),
            ),
            ("/camera/pose", _pose_stamped(frame.camera_nav_pose, ns)),
            ("/gt/camera/pose", _pose_stamped(frame.camera_pose, ns)),
            ("/gt/depth", array_to_image(frame.depth, encoding="32FC1", header=make_header(ns, FRAME_CAMERA))),
        ]
    if frame.lidar_points is not None:
        out.append(("/lidar/points", array_to_pointcloud2(frame.lidar_points, header=make_header(ns, FRAME_LIDAR))))
    if frame.lidar_ambient is not None:
        header = make_header(ns, FRAME_LIDAR)
        out.append(("/lidar/ambient", array_to_image(frame.lidar_ambient, encoding="mono16", header=header)))
        if frame.ambient_k is not None:
            ah, aw = frame.lidar_ambient.shape
            out.append(
                (
                    "/lidar/ambient/camera_info",
                    intrinsics_to_camera_info(_intrinsics(frame.ambient_k, aw, ah), header=header),
                )
            )
    if frame.radar_points is not None:
        out.append(("/radar/points", array_to_pointcloud2(frame.radar_points, header=make_header(ns, FRAME_RADAR))))
    if frame.radar_points is not None or frame.boxes:
        out.append(("/gt/boxes", _boxes(frame)))
    if frame.homography is not None:
        out.append(("/gt/homography", _homography(frame.homography, ns)))
    return out


def write_frames(bag: BagWriter, frames: Iterable[Frame]) -> int:
    """Serialise frames into an open BagWriter; returns the number of messages written."""
    sensor_qos, gt_qos = [to_bag_qos(qos_profile_sensor_data)], [to_bag_qos(QoSProfile(depth=10))]
    count = 0
    for frame in frames:
        for topic, msg in frame_messages(frame):
            name = type_name(msg)
            bag.add_topic(topic, name, qos=sensor_qos if topic in SENSOR_TOPICS else gt_qos)
            bag.write(topic, name, frame.stamp_ns, serialize(msg))
            count += 1
    return count


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def sensors_yaml(scene, first: Frame, *, seconds: float, rate_hz: float) -> dict:
    """Contents of sensors.yaml: intrinsics, extrinsics (base_link -> sensor 4x4), noise, seed."""
    doc = {"scene": scene.name, "seed": scene.seed, "seconds": seconds, "rate_hz": rate_hz, "frames": {}}
    names = {"camera": FRAME_CAMERA, "lidar": FRAME_LIDAR, "radar": FRAME_RADAR, "ambient": FRAME_LIDAR}
    for sensor, ext in first.extrinsics.items():
        entry = {"frame_id": names.get(sensor, sensor), "base_link_to_sensor": _plain(ext)}
        cfg = getattr(scene.config, sensor, None)
        if dataclasses.is_dataclass(cfg):
            entry["config"] = {k: _plain(v) for k, v in flatten(cfg).items()}
        doc["frames"][sensor] = entry
    if first.camera_k is not None:
        h, w = first.rgb.shape[:2]
        doc["frames"]["camera"]["intrinsics"] = {"width": w, "height": h, "k": _plain(first.camera_k)}
    if first.ambient_k is not None:
        h, w = first.lidar_ambient.shape
        doc["frames"]["ambient"]["intrinsics"] = {"width": w, "height": h, "k": _plain(first.ambient_k)}
        doc["frames"]["ambient"]["note"] = (
            "pinhole-like ambient view published on /lidar/ambient (frame_id lidar); base_link_to_sensor is its "
            "optical frame (x right, y down, z forward), which is the lidar frame's axes re-ordered when the mounts agree"
        )
    doc["nav_noise"] = {k: _plain(v) for k, v in flatten(scene.config.nav).items()}
    return doc


def write_scene_bag(scene, out: str | Path, *, seconds: float, rate_hz: float, compression: bool = True) -> dict:
    """Render `scene` for `seconds` at `rate_hz` into bag directory `out` (+ scene_mesh.ply, sensors.yaml)."""
    import open3d as o3d
    import yaml

    out = Path(out)
    first: Frame | None = None
    count = 0

    def frames():
        nonlocal first
        for f in scene.frames(seconds=seconds, rate_hz=rate_hz):
            first = first or f
            yield f

    with BagWriter(out, compression=compression) as bag:
        count = write_frames(bag, frames())
    mesh = scene.scene_mesh(0.0)
    tm = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(mesh.vertices), o3d.utility.Vector3iVector(mesh.triangles)
    )
    o3d.io.write_triangle_mesh(str(out / "scene_mesh.ply"), tm, write_ascii=False, compressed=False)
    if first is not None:
        doc = sensors_yaml(scene, first, seconds=seconds, rate_hz=rate_hz)
        (out / "sensors.yaml").write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    return {"messages": count, "path": str(out)}
