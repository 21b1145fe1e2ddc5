"""ICP aligner node: LiDAR odometry on KISS-ICP with degeneracy-aware prior fusion, and
registration of an incoming cloud (the trainer's export) to the current map.

Inputs: /lidar/points (PointCloud2 x, y, z [, t]), the pose prior (prior_topic: nav_msgs/Odometry
or geometry_msgs/PoseStamped, map -> base_link), /icp/cloud_in (PointCloud2 in the map frame).
Outputs: /icp/odom (Odometry map -> base_link), /icp/registered_scan (deskewed scan in the map
frame), /icp/local_map (throttled), /icp/registration (one Registration per alignment), /tf
(REP-105: map -> odom -> base_link, with publish_tf).
The odometry frame is aligned with the map at the first scan's prior (else it is the first
scan's base_link). A looped replay (stamps jumping back) resets the map. While the scans are stale
(node.stale_warn_s) each prior gives a coasted /icp/odom and /tf, flagged as the `coasting` fault.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import Odometry
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2

from seafuse_common.diagnostics import WARN
from seafuse_fusion.icp import extrinsics
from seafuse_fusion.icp.config import IcpNodeConfig
from seafuse_fusion.icp.preprocess import CloudError
from seafuse_fusion.icp.registration import CloudRegistrar, RegistrationResult
from seafuse_fusion.icp.tracker import DISAGREEMENT_WINDOW, AnchoredOdometry, AnchoredPose, PriorCheck, TrackedPose
from seafuse_ros.convert import (
    ConversionError,
    array_to_pointcloud2,
    make_header,
    matrix_to_pose,
    matrix_to_transform,
    pointcloud2_to_array,
    pose_to_matrix,
    time_to_ns,
    xyz_array,
    xyz_to_cloud_array,
)
from seafuse_ros.node import SeaFuseNode, run_node

COASTING_FAULT = "coasting"
"""/diagnostics fault key while odometry is carried on the prior because scans are stale."""


class IcpNode(SeaFuseNode):
    NODE_NAME = "icp_aligner"
    CONFIG = IcpNodeConfig

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME, config_cls=self.CONFIG)
        cfg: IcpNodeConfig = self.config
        base_to_lidar = extrinsics.base_to_lidar(cfg.base_to_lidar, cfg.sensors_file)
        self.tracker = AnchoredOdometry(cfg.odometry, cfg.registration.degeneracy, base_to_lidar)
        self.registrar = CloudRegistrar(cfg.registration)
        source = cfg.sensors_file or "parameter base_to_lidar"
        self.get_logger().info(f"base_link -> lidar from {source}:\n{np.array2string(base_to_lidar, precision=4)}")
        self.resets = 0
        self.degenerate_scans = 0
        self.coasted_poses = 0
        self._last_map_stamp: int | None = None
        qos = qos_profile_sensor_data
        self.create_subscription(PointCloud2, cfg.scan_topic, self.on_scan, qos)
        # The trainer's exports come minutes apart: report the cloud's age, never grade it.
        self.create_subscription(PointCloud2, cfg.cloud_in_topic, self.on_cloud_in, qos, graded_age=False)
        if cfg.prior_type == "odometry":
            self.create_subscription(Odometry, cfg.prior_topic, self.on_prior, qos)
        elif cfg.prior_type == "pose":
            self.create_subscription(PoseStamped, cfg.prior_topic, self.on_prior, qos)
        self.pub_odom = self.create_publisher(Odometry, "/icp/odom", 10)
        self.pub_scan = self.create_publisher(PointCloud2, "/icp/registered_scan", 5)
        self.pub_map = self.create_publisher(PointCloud2, "/icp/local_map", 2)
        self.pub_reg = self.create_publisher(_registration_type(), "/icp/registration", 10)
        self.pub_tf = self.create_publisher(_tf_type(), "/tf", 100) if cfg.publish_tf else None

    def on_time_jump(self, topic: str, stamp_ns: int) -> None:
        self.get_logger().info(f"{topic}: time jumped back, resetting the odometry map")
        self.tracker.reset()
        self.diag.clear_fault(COASTING_FAULT)
        self._last_map_stamp = None
        self.resets += 1
        self.diag.set_value("resets", self.resets)

    # -- inputs ------------------------------------------------------------------------------
    def on_prior(self, msg) -> None:
        topic = self.config.prior_topic
        stamp = time_to_ns(msg.header.stamp)
        self.diag.received(topic)
        pose = msg.pose.pose if isinstance(msg, Odometry) else msg.pose
        try:
            mat = pose_to_matrix(pose)
        except (ConversionError, ValueError) as exc:
            return self.reject(topic, "bad_pose", str(exc), stamp_ns=stamp)
        if not np.isfinite(mat).all():
            return self.reject(topic, "nan_pose", "non-finite pose", stamp_ns=stamp)
        self.tracker.add_prior(stamp, mat)
        if self.input_stale(self.config.scan_topic):
            self._coast(stamp)
        self.diag.accepted(topic, 0.0)
        self.ack(topic, stamp)

    def _cloud_xyz(self, topic: str, msg) -> tuple[np.ndarray, np.ndarray | None] | None:
        """(xyz [N x 3], t [N] or None), or None after rejecting the message."""
        stamp = time_to_ns(msg.header.stamp)
        try:
            arr = pointcloud2_to_array(msg)
        except ConversionError as exc:
            return self.reject(topic, "bad_cloud", str(exc), stamp_ns=stamp)
        names = arr.dtype.names or ()
        missing = [n for n in ("x", "y", "z") if n not in names]
        if missing:
            return self.reject(topic, "missing_fields", f"cloud lacks {missing} (has {list(names)})", stamp_ns=stamp)
        if arr.size == 0:
            return self.reject(topic, "empty_cloud", "cloud has no points", stamp_ns=stamp)
        xyz = xyz_array(arr, drop_invalid=False)
        bad = ~np.isfinite(xyz).all(axis=1)
        if bad.any():
            return self.reject(topic, "nan_points", f"{int(bad.sum())} of {len(xyz)} points non-finite", stamp_ns=stamp)
        times = arr["t"].astype(np.float64) if "t" in names else None
        return xyz, times

    def on_scan(self, msg: PointCloud2) -> None:
        topic, stamp = self.config.scan_topic, time_to_ns(msg.header.stamp)
        self.diag.received(topic)
        start = time.perf_counter()
        got = self._cloud_xyz(topic, msg)
        if got is None:
            return
        was_coasting = self.tracker.coasting
        try:
            tracked = self.tracker.register(stamp, *got)
        except CloudError as exc:
            return self.reject(topic, "too_few_points", str(exc), stamp_ns=stamp)
        if tracked.prior_check is not None:
            self._report_prior(tracked.prior_check)
        if was_coasting:
            self.diag.clear_fault(COASTING_FAULT)
            self.get_logger().info(f"{topic} is back: scan matching again")
        self.diag.set_value("mode", "lidar")
        self._publish_odometry(msg.header.frame_id, tracked)
        self.diag.accepted(topic, time.perf_counter() - start)
        self.diag.set_value("last_scan_ms", f"{1000 * tracked.scan.runtime_s:.1f}")
        self.degenerate_scans += int(tracked.scan.degeneracy.degenerate)
        self.diag.set_value("degenerate_scans", self.degenerate_scans)
        self.ack(topic, stamp)

    def on_cloud_in(self, msg: PointCloud2) -> None:
        topic, stamp = self.config.cloud_in_topic, time_to_ns(msg.header.stamp)
        self.diag.received(topic)
        got = self._cloud_xyz(topic, msg)
        if got is None:
            return
        if not self.tracker.has_map:
            return self.reject(topic, "no_map", "no LiDAR map yet", stamp_ns=stamp)
        try:
            # The export is georeferenced by the navigation poses: identity is the prior; the
            # registrar falls back to global initialisation when that result is poor.
            result = self.registrar.register(got[0], self.tracker.map_cloud(), init=np.eye(4))
        except CloudError as exc:
            return self.reject(topic, "too_few_points", str(exc), stamp_ns=stamp)
        self.publish_counted(self.pub_reg, self._registration_msg(stamp, msg.header.frame_id, result))
        self.diag.accepted(topic, result.runtime_s)
        self.ack(topic, stamp)

    # -- outputs -----------------------------------------------------------------------------
    def _report_prior(self, check: PriorCheck) -> None:
        """Diagnose a prior that contradicts the scans where they constrain the pose (a wrong extrinsic)."""
        self.diag.set_value("prior_disagreement_m", f"{check.median_m:.2f}")
        if check.contradicts:
            self.get_logger().warning(
                f"pose prior disagrees with the scans by {check.median_m:.1f} m (median of {DISAGREEMENT_WINDOW}) "
                "on the directions the scans constrain: check base_to_lidar / sensors_file and the prior's frame",
                throttle_duration_sec=10.0,
            )

    def _coast(self, stamp: int) -> None:
        """Scans are stale: publish the pose carried on the prior's motion and flag it in /diagnostics."""
        first = not self.tracker.coasting
        coasted = self.tracker.coast(stamp)
        if coasted is None:
            return
        if first:
            self.get_logger().warning(f"no scan on {self.config.scan_topic}: coasting on the pose prior")
        message = f"coasting on the pose prior, {coasted.since_scan_s:.1f} s since the last scan"
        self.diag.set_fault(COASTING_FAULT, WARN, message)
        self.diag.set_value("mode", "coasting")
        self.coasted_poses += 1
        self.diag.set_value("coasted_poses", self.coasted_poses)
        self._publish_pose(coasted)

    def _publish_pose(self, pose: AnchoredPose) -> None:
        """/icp/odom and /tf of one pose (a scan's or a coasted one)."""
        cfg: IcpNodeConfig = self.config
        odom = Odometry()
        odom.header = make_header(pose.stamp_ns, cfg.map_frame)
        odom.child_frame_id = cfg.base_frame
        odom.pose.pose = matrix_to_pose(pose.map_base)
        odom.pose.covariance = pose.covariance.reshape(-1).tolist()
        self.publish_counted(self.pub_odom, odom)
        if self.pub_tf is not None:
            self.publish_counted(self.pub_tf, self._tf_msg(pose))

    def _publish_odometry(self, frame: str, tracked: TrackedPose) -> None:
        cfg: IcpNodeConfig = self.config
        stamp = tracked.stamp_ns
        self._publish_pose(tracked)
        header = make_header(stamp, cfg.map_frame)
        cloud = xyz_to_cloud_array(tracked.world_points)
        self.publish_counted(self.pub_scan, array_to_pointcloud2(cloud, header=header))
        self.publish_counted(self.pub_reg, self._odometry_registration(frame, tracked))
        if self._last_map_stamp is None or stamp - self._last_map_stamp >= cfg.local_map_period_s * 1e9:
            self._last_map_stamp = stamp
            local = self.tracker.map_cloud(cfg.local_map_max_points)
            self.publish_counted(self.pub_map, array_to_pointcloud2(xyz_to_cloud_array(local), header=header))

    def _tf_msg(self, tracked: AnchoredPose):
        """REP-105 /tf: map -> odom -> base_link, whose product is /icp/odom's pose."""
        cfg: IcpNodeConfig = self.config
        return _tf_type()(transforms=[
            TransformStamped(header=make_header(tracked.stamp_ns, cfg.map_frame), child_frame_id=cfg.odom_frame,
                             transform=matrix_to_transform(tracked.map_odom)),
            TransformStamped(header=make_header(tracked.stamp_ns, cfg.odom_frame), child_frame_id=cfg.base_frame,
                             transform=matrix_to_transform(tracked.odom_base)),
        ])  # fmt: skip

    def _odometry_registration(self, frame: str, tracked: TrackedPose):
        result = tracked.scan
        msg = _registration_type()()
        msg.header = make_header(tracked.stamp_ns, self.config.map_frame)
        msg.source_frame, msg.target_frame = frame, self.config.map_frame
        msg.transform = tracked.map_lidar.reshape(-1).tolist()
        msg.covariance = tracked.covariance.reshape(-1).tolist()
        msg.fitness, msg.inlier_rmse = float("nan"), float("nan")  # KISS-ICP does not expose them
        msg.max_correspondence_distance = 3.0 * result.threshold
        msg.iterations = 0
        msg.converged = True
        msg.degenerate = bool(result.degeneracy.degenerate)
        msg.hessian_eigenvalues = [float(v) for v in result.degeneracy.eigenvalues]
        msg.runtime_s = float(result.runtime_s)
        return msg

    def _registration_msg(self, stamp: int, frame: str, result: RegistrationResult):
        msg = _registration_type()()
        msg.header = make_header(stamp, self.config.map_frame)
        msg.source_frame, msg.target_frame = frame, self.config.map_frame
        msg.transform = result.transformation.reshape(-1).tolist()
        msg.covariance = result.covariance.reshape(-1).tolist()
        msg.fitness, msg.inlier_rmse = float(result.fitness), float(result.inlier_rmse)
        msg.max_correspondence_distance = float(result.max_correspondence_distance)
        msg.iterations = int(result.iterations)
        msg.converged, msg.degenerate = bool(result.converged), bool(result.degenerate)
        msg.hessian_eigenvalues = [float(v) for v in result.hessian_eigenvalues]
        msg.runtime_s = float(result.runtime_s)
        return msg


def _tf_type():
    from tf2_msgs.msg import TFMessage

    return TFMessage


def _registration_type():
    from seafuse_msgs.msg import Registration

    return Registration


def main(args=None) -> int:
    return run_node(IcpNode, args)


if __name__ == "__main__":
    sys.exit(main())
