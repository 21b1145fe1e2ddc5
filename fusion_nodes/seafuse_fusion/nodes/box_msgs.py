"""Detector boxes <-> ROS messages: seafuse_msgs/BevBoxArray, vision_msgs/Detection3DArray and the
RViz / Foxglove markers. A loop per box, never per point.

Detection3DArray carries one Detection3D per box: its bbox (centre pose with the yaw as a rotation
about z, size = length, width, height) and one ObjectHypothesisWithPose (class_id = the class label,
e.g. "car", score, the same centre pose). Frames: the header frame (base_link), REP-103.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseWithCovariance, Quaternion, Vector3
from scipy.spatial.transform import Rotation
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from seafuse_fusion.detector.types import Boxes
from seafuse_ros.convert import make_header

CLASS_COLOURS = ((1.0, 0.3, 0.1), (1.0, 0.85, 0.0), (0.2, 0.9, 0.4), (0.6, 0.6, 1.0))


def _yaw(yaw: float) -> float:
    """Yaw wrapped to (-pi, pi]."""
    return float(np.arctan2(np.sin(yaw), np.cos(yaw)))


def boxes_to_msg(boxes: Boxes, labels: tuple[str, ...], *, stamp_ns: int, frame_id: str, camera_only: bool):
    """Boxes -> seafuse_msgs/BevBoxArray (label = labels[class_id])."""
    from seafuse_msgs.msg import BevBox, BevBoxArray

    out = BevBoxArray(header=make_header(stamp_ns, frame_id), camera_only=bool(camera_only))
    for i in range(len(boxes)):
        c, s, v = boxes.centers[i], boxes.sizes[i], boxes.velocity[i]
        cid = int(boxes.class_id[i])
        out.boxes.append(
            BevBox(
                center=Point(x=float(c[0]), y=float(c[1]), z=float(c[2])),
                size=Vector3(x=float(s[0]), y=float(s[1]), z=float(s[2])),
                yaw=_yaw(boxes.yaw[i]),
                velocity=Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2])),
                class_id=cid,
                label=labels[cid] if cid < len(labels) else str(cid),
                score=float(boxes.score[i]),
            )
        )
    return out


def msg_to_boxes(msg) -> Boxes:
    """BevBoxArray -> Boxes."""
    b = msg.boxes
    return Boxes(
        centers=np.array([[x.center.x, x.center.y, x.center.z] for x in b], np.float32).reshape(-1, 3),
        sizes=np.array([[x.size.x, x.size.y, x.size.z] for x in b], np.float32).reshape(-1, 3),
        yaw=np.array([x.yaw for x in b], np.float32),
        class_id=np.array([x.class_id for x in b], np.int64),
        score=np.array([x.score for x in b], np.float32),
        velocity=np.array([[x.velocity.x, x.velocity.y, x.velocity.z] for x in b], np.float32).reshape(-1, 3),
    )


def _pose(center, yaw: float) -> Pose:
    half = 0.5 * _yaw(yaw)
    return Pose(position=Point(x=float(center[0]), y=float(center[1]), z=float(center[2])),
                orientation=Quaternion(x=0.0, y=0.0, z=float(np.sin(half)), w=float(np.cos(half))))  # fmt: skip


def boxes_to_detections(boxes: Boxes, labels: tuple[str, ...], *, stamp_ns: int, frame_id: str):
    """Boxes -> vision_msgs/Detection3DArray (module docstring)."""
    from vision_msgs.msg import BoundingBox3D, Detection3D, Detection3DArray, ObjectHypothesis, ObjectHypothesisWithPose

    header = make_header(stamp_ns, frame_id)
    out = Detection3DArray(header=header)
    for i in range(len(boxes)):
        cid = int(boxes.class_id[i])
        pose = _pose(boxes.centers[i], float(boxes.yaw[i]))
        size = Vector3(x=float(boxes.sizes[i, 0]), y=float(boxes.sizes[i, 1]), z=float(boxes.sizes[i, 2]))
        hypothesis = ObjectHypothesis(
            class_id=labels[cid] if cid < len(labels) else str(cid), score=float(boxes.score[i])
        )
        result = ObjectHypothesisWithPose(hypothesis=hypothesis, pose=PoseWithCovariance(pose=pose))
        out.detections.append(Detection3D(header=header, bbox=BoundingBox3D(center=pose, size=size), results=[result]))
    return out


def detections_to_boxes(msg, labels: tuple[str, ...]) -> Boxes:
    """Detection3DArray -> Boxes: the best hypothesis of each detection, class_id its label's index in
    labels (detections of other labels are dropped); yaw from the bbox orientation about z."""
    rows = []
    for det in msg.detections:
        if not det.results:
            continue
        best = max(det.results, key=lambda r: r.hypothesis.score).hypothesis
        if best.class_id not in labels:
            continue
        p, q, s = det.bbox.center.position, det.bbox.center.orientation, det.bbox.size
        yaw = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_euler("ZYX")[0]
        rows.append([p.x, p.y, p.z, s.x, s.y, s.z, _yaw(yaw), labels.index(best.class_id), best.score])
    arr = np.asarray(rows, np.float64).reshape(-1, 9)
    return Boxes(arr[:, 0:3].astype(np.float32), arr[:, 3:6].astype(np.float32), arr[:, 6].astype(np.float32),
                 arr[:, 7].astype(np.int64), arr[:, 8].astype(np.float32), np.zeros((len(arr), 3), np.float32))  # fmt: skip


def markers_msg(boxes_msg) -> MarkerArray:
    """Line-strip box outlines and text labels ('boat 0.87') for RViz / Foxglove."""
    out = MarkerArray(markers=[Marker(header=boxes_msg.header, action=Marker.DELETEALL)])
    for i, b in enumerate(boxes_msg.boxes):
        r, g, bl = CLASS_COLOURS[b.class_id % len(CLASS_COLOURS)]
        colour = ColorRGBA(r=r, g=g, b=bl, a=1.0)
        c, s = np.cos(b.yaw), np.sin(b.yaw)
        hl, hw = b.size.x / 2, b.size.y / 2
        pts = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw), (hl, hw)]
        line = Marker(
            header=boxes_msg.header, ns="boxes", id=i, type=Marker.LINE_STRIP, action=Marker.ADD, color=colour
        )
        line.scale.x = 0.15
        line.pose.orientation.w = 1.0
        line.points = [Point(x=b.center.x + c * u - s * v, y=b.center.y + s * u + c * v, z=b.center.z) for u, v in pts]
        text = Marker(header=boxes_msg.header, ns="labels", id=i, type=Marker.TEXT_VIEW_FACING, action=Marker.ADD,
                      color=colour, text=f"{b.label} {b.score:.2f}")  # fmt: skip
        text.scale.z = 1.0
        text.pose.position = Point(x=b.center.x, y=b.center.y, z=b.center.z + b.size.z / 2 + 1.0)
        text.pose.orientation.w = 1.0
        out.markers += [line, text]
    return out
