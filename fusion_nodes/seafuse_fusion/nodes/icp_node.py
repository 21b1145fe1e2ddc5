"""ICP aligner node: LiDAR odometry on KISS-ICP with degeneracy-aware prior fusion, and
registration of an incoming cloud (the trainer's export) to the current map.

Inputs: /lidar/points (PointCloud2 x, y, z [, t]), the pose prior (prior_topic: nav_msgs/Odometry
or geometry_msgs/PoseStamped, map -> base_link), /icp/cloud_in (PointCloud2 in the map frame).
Outputs: /icp/odom (Odometry map -> base_link), /icp/registered_scan (deskewed scan in the map
frame), /icp/local_map (throttled), /icp/registration (one Registration per alignment), /tf
(REP-105: map -> odom -> base_link, with publish_tf).
The odometry frame is aligned with the map at the first scan's prior (else it is the first
scan's base_link). A looped replay (stamps jumping back) resets the map.
"""

from __future__ import annotations

import sys
import time
from collections import deque

import numpy as np
from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import Odometry
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2

from seafuse_bags.ros.convert import (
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
from seafuse_bags.ros.node import SeaFuseNode, run_node
from seafuse_fusion.icp import degeneracy, extrinsics
from seafuse_fusion.icp.config import IcpNodeConfig
from seafuse_fusion.icp.odometry import LidarOdometry, OdometryResult
from seafuse_fusion.icp.preprocess import CloudError
from seafuse_fusion.icp.registration import CloudRegistrar, RegistrationResult

# Median over the last scans of the prior's disagreement with ICP on the directions the scans
# constrain: GNSS noise gives ~0.2-0.5 m on the shipped bags, a wrong extrinsic tens of metres.
DISAGREEMENT_WINDOW = 10
DISAGREEMENT_WARN_M = 5.0


class IcpNode(SeaFuseNode):
    NODE_NAME = "icp_aligner"

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME, config_cls=IcpNodeConfig)
        cfg: IcpNodeConfig = self.config
        self.odometry = LidarOdometry(cfg.odometry, cfg.registration.degeneracy)
        self.registrar = CloudRegistrar(cfg.registration)
        self.base_to_lidar = extrinsics.base_to_lidar(cfg.base_to_lidar, cfg.sensors_file)
        source = cfg.sensors_file or "parameter base_to_lidar"
        self.get_logger().info(f"base_link -> lidar from {source}:\n{np.array2string(self.base_to_lidar, precision=4)}")
        self._priors: deque[tuple[int, np.ndarray]] = deque(maxlen=400)
        self._disagreement: deque[float] = deque(maxlen=DISAGREEMENT_WINDOW)
        self._rng = np.random.default_rng(0)
        self.resets = 0
        self.degenerate_scans = 0
        self._reset_state()
        qos = qos_profile_sensor_data
        self.create_subscription(PointCloud2, cfg.scan_topic, self.on_scan, qos)
        self.create_subscription(PointCloud2, cfg.cloud_in_topic, self.on_cloud_in, qos)
        if cfg.prior_type == "odometry":
            self.create_subscription(Odometry, cfg.prior_topic, self.on_prior, qos)
        elif cfg.prior_type == "pose":
            self.create_subscription(PoseStamped, cfg.prior_topic, self.on_prior, qos)
        self.pub_odom = self.create_publisher(Odometry, "/icp/odom", 10)
        self.pub_scan = self.create_publisher(PointCloud2, "/icp/registered_scan", 5)
        self.pub_map = self.create_publisher(PointCloud2, "/icp/local_map", 2)
        self.pub_reg = self.create_publisher(_registration_type(), "/icp/registration", 10)
        self.pub_tf = self.create_publisher(_tf_type(), "/tf", 100) if cfg.publish_tf else None

    def _reset_state(self) -> None:
        self.odometry.reset()
        self.map_from_odom: np.ndarray | None = None  # map <- lidar pose of the first scan
        self._last_map_stamp: int | None = None
        self._priors.clear()
        self._disagreement.clear()

    def on_time_jump(self, topic: str, stamp_ns: int) -> None:
        self.get_logger().info(f"{topic}: time jumped back, resetting the odometry map")
        self._reset_state()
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
        self._priors.append((stamp, mat))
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
        xyz, times = got
        prior_map = self._prior_at(stamp)
        if self.map_from_odom is None:
            base = prior_map if prior_map is not None else np.eye(4)
            self.map_from_odom = base @ self.base_to_lidar
        prior = None
        if prior_map is not None:
            prior = np.linalg.inv(self.map_from_odom) @ prior_map @ self.base_to_lidar
        try:
            result = self.odometry.register_frame(xyz, times, prior=prior)
        except CloudError as exc:
            return self.reject(topic, "too_few_points", str(exc), stamp_ns=stamp)
        if prior is not None:
            self._check_prior(prior, result)
        self._publish_odometry(msg, stamp, result)
        self.diag.accepted(topic, time.perf_counter() - start)
        self.diag.set_value("last_scan_ms", f"{1000 * result.runtime_s:.1f}")
        self.degenerate_scans += int(result.degeneracy.degenerate)
        self.diag.set_value("degenerate_scans", self.degenerate_scans)
        self.ack(topic, stamp)

    def on_cloud_in(self, msg: PointCloud2) -> None:
        topic, stamp = self.config.cloud_in_topic, time_to_ns(msg.header.stamp)
        self.diag.received(topic)
        got = self._cloud_xyz(topic, msg)
        if got is None:
            return
        if self.map_from_odom is None or self.odometry.frames == 0:
            return self.reject(topic, "no_map", "no LiDAR map yet", stamp_ns=stamp)
        local = self.odometry.local_map()
        target = local @ self.map_from_odom[:3, :3].T + self.map_from_odom[:3, 3]
        try:
            # The export is georeferenced by the navigation poses: identity is the prior; the
            # registrar falls back to global initialisation when that result is poor.
            result = self.registrar.register(got[0], target, init=np.eye(4))
        except CloudError as exc:
            return self.reject(topic, "too_few_points", str(exc), stamp_ns=stamp)
        self.publish_counted(self.pub_reg, self._registration_msg(stamp, msg.header.frame_id, result))
        self.diag.accepted(topic, result.runtime_s)
        self.ack(topic, stamp)

    # -- helpers -----------------------------------------------------------------------------
    def _check_prior(self, prior: np.ndarray, result: OdometryResult) -> None:
        """Diagnose a prior that contradicts the scans where they constrain the pose (the tidal_flat
        replay with an identity extrinsic: ~39 m median, and an ATE of 45 m)."""
        metres, _ = degeneracy.prior_disagreement(result.icp_pose, prior, result.degeneracy)
        self._disagreement.append(metres)
        median = float(np.median(self._disagreement))
        self.diag.set_value("prior_disagreement_m", f"{median:.2f}")
        if len(self._disagreement) == DISAGREEMENT_WINDOW and median > DISAGREEMENT_WARN_M:
            self.get_logger().warning(
                f"pose prior disagrees with the scans by {median:.1f} m (median of {DISAGREEMENT_WINDOW}) on the "
                "directions the scans constrain: check base_to_lidar / sensors_file and the prior's frame",
                throttle_duration_sec=10.0,
            )

    def _prior_at(self, stamp: int) -> np.ndarray | None:
        """map -> base_link prior nearest to stamp within prior_max_age_s, or None."""
        if not self._priors:
            return None
        best_stamp, best = min(self._priors, key=lambda p: abs(p[0] - stamp))
        if abs(best_stamp - stamp) > self.config.odometry.prior_max_age_s * 1e9:
            return None
        return best

    def _publish_odometry(self, msg: PointCloud2, stamp: int, result: OdometryResult) -> None:
        cfg: IcpNodeConfig = self.config
        map_lidar = self.map_from_odom @ result.pose
        map_base = map_lidar @ np.linalg.inv(self.base_to_lidar)
        odom = Odometry()
        odom.header = make_header(stamp, cfg.map_frame)
        odom.child_frame_id = cfg.base_frame
        odom.pose.pose = matrix_to_pose(map_base)
        odom.pose.covariance = _pose_covariance(result).reshape(-1).tolist()
        self.publish_counted(self.pub_odom, odom)
        if self.pub_tf is not None:
            self.publish_counted(self.pub_tf, self._tf_msg(stamp, result))
        world = result.deskewed @ map_lidar[:3, :3].T + map_lidar[:3, 3]
        header = make_header(stamp, cfg.map_frame)
        self.publish_counted(self.pub_scan, array_to_pointcloud2(xyz_to_cloud_array(world), header=header))
        reg = self._odometry_registration(stamp, msg.header.frame_id, map_lidar, result)
        self.publish_counted(self.pub_reg, reg)
        if self._last_map_stamp is None or stamp - self._last_map_stamp >= cfg.local_map_period_s * 1e9:
            self._last_map_stamp = stamp
            local = self.odometry.local_map()
            if len(local) > cfg.local_map_max_points:
                local = local[self._rng.choice(len(local), cfg.local_map_max_points, replace=False)]
            local = local @ self.map_from_odom[:3, :3].T + self.map_from_odom[:3, 3]
            self.publish_counted(self.pub_map, array_to_pointcloud2(xyz_to_cloud_array(local), header=header))

    def _tf_msg(self, stamp: int, result: OdometryResult):
        """REP-105 /tf: odom -> base_link = the odometry (identity at the first scan), map -> odom = the
        alignment of the odometry frame to the map, so that their product is /icp/odom's pose."""
        cfg: IcpNodeConfig = self.config
        odom_base = self.base_to_lidar @ result.pose @ np.linalg.inv(self.base_to_lidar)
        map_odom = self.map_from_odom @ np.linalg.inv(self.base_to_lidar)
        return _tf_type()(transforms=[
            TransformStamped(header=make_header(stamp, cfg.map_frame), child_frame_id=cfg.odom_frame,
                             transform=matrix_to_transform(map_odom)),
            TransformStamped(header=make_header(stamp, cfg.odom_frame), child_frame_id=cfg.base_frame,
                             transform=matrix_to_transform(odom_base)),
        ])  # fmt: skip

    def _odometry_registration(self, stamp: int, frame: str, map_lidar: np.ndarray, result: OdometryResult):
        msg = _registration_type()()
        msg.header = make_header(stamp, self.config.map_frame)
        msg.source_frame, msg.target_frame = frame, self.config.map_frame
        msg.transform = map_lidar.reshape(-1).tolist()
        msg.covariance = _pose_covariance(result).reshape(-1).tolist()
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


def _pose_covariance(result: OdometryResult) -> np.ndarray:
    """Diagonal 6x6 covariance from the degeneracy analysis: sigma^2 / (N lambda) per direction
    (centred, scaled twist coordinates mapped back to metres / radians); unconstrained directions
    get a large variance so that a downstream filter trusts the prior there."""
    rep = result.degeneracy
    n = max(len(result.source), 1)
    sigma2 = max(result.threshold, 1e-3) ** 2
    inv = 1.0 / np.clip(rep.eigenvalues * n, 1e-9, None)
    cov = (rep.eigenvectors * inv) @ rep.eigenvectors.T * sigma2
    scale = np.r_[np.ones(3), np.full(3, 1.0 / rep.length_scale)]
    cov = cov * np.outer(scale, scale)
    return np.clip(cov, -1e6, 1e6)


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
