"""Map-anchored LiDAR odometry (no rclpy): the pose priors by stamp, the map <- odometry anchor,
the pose covariance from the degeneracy analysis and the prior-disagreement check around
`LidarOdometry`. The ICP node converts messages, calls `AnchoredOdometry` and publishes what it
returns.

Frames: KISS-ICP estimates lidar poses in the odometry frame (the first scan's lidar frame); the
prior is a map -> base_link pose; `base_to_lidar` (p_base = T p_lidar) relates the two. The
odometry frame is anchored in the map at the first scan's prior (else at the first scan).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from seafuse_common.stamps import StampedBuffer
from seafuse_fusion.icp import degeneracy
from seafuse_fusion.icp.config import DegeneracyConfig, OdometryConfig
from seafuse_fusion.icp.odometry import LidarOdometry, OdometryResult

PRIOR_CAPACITY = 400
"""Pose priors kept for the lookup by stamp (about 40 s of a 10 Hz navigation solution)."""
DISAGREEMENT_WINDOW = 10
"""Scans over which the median prior-vs-ICP disagreement is taken."""
DISAGREEMENT_WARN_M = 5.0
"""Median disagreement (m) past which the prior is reported as contradicting the scans (GNSS noise
gives well under 1 m, a wrong extrinsic tens of metres)."""


def pose_covariance(result: OdometryResult) -> np.ndarray:
    """6x6 covariance (x y z, roll pitch yaw) of a scan's pose: sigma^2 / (N lambda)
    per eigen-direction of the degeneracy Hessian, mapped back to metres / radians; unconstrained
    directions get a large variance (clipped at 1e6) so that a downstream filter trusts the prior."""
    rep = result.degeneracy
    n = max(len(result.source), 1)
    sigma2 = max(result.threshold, 1e-3) ** 2
    inv = 1.0 / np.clip(rep.eigenvalues * n, 1e-9, None)
    cov = (rep.eigenvectors * inv) @ rep.eigenvectors.T * sigma2
    scale = np.r_[np.ones(3), np.full(3, 1.0 / rep.length_scale)]
    cov = cov * np.outer(scale, scale)
    return np.clip(cov, -1e6, 1e6)


class MapAnchor:
    """The odometry frame's pose in the map and the frame changes that follow from it."""

    def __init__(self, base_to_lidar: np.ndarray) -> None:
        self.base_to_lidar = base_to_lidar
        self.map_from_odom: np.ndarray | None = None
        """4x4 map <- odometry frame (the first scan's lidar pose in the map), None before it."""

    def anchor(self, prior_map: np.ndarray | None) -> None:
        """Fix the anchor at the first scan: its prior (map <- base_link), else identity."""
        if self.map_from_odom is None:
            base = prior_map if prior_map is not None else np.eye(4)
            self.map_from_odom = base @ self.base_to_lidar

    def prior_in_odom(self, prior_map: np.ndarray) -> np.ndarray:
        """A map <- base_link prior as the lidar pose in the odometry frame."""
        return np.linalg.inv(self.map_from_odom) @ prior_map @ self.base_to_lidar

    def map_lidar(self, pose: np.ndarray) -> np.ndarray:
        """Lidar pose in the odometry frame -> lidar pose in the map."""
        return self.map_from_odom @ pose

    def map_base(self, map_lidar: np.ndarray) -> np.ndarray:
        """Lidar pose in the map -> base_link pose in the map."""
        return map_lidar @ np.linalg.inv(self.base_to_lidar)

    def odom_base(self, pose: np.ndarray) -> np.ndarray:
        """REP-105 odom <- base_link (identity at the first scan) for a lidar pose in the odometry frame."""
        return self.base_to_lidar @ pose @ np.linalg.inv(self.base_to_lidar)

    def map_odom(self) -> np.ndarray:
        """REP-105 map <- odom, so that map_odom @ odom_base is the base_link pose in the map."""
        return self.map_from_odom @ np.linalg.inv(self.base_to_lidar)

    def to_map(self, points: np.ndarray) -> np.ndarray:
        """Points [N x 3] in the odometry frame -> map frame."""
        return points @ self.map_from_odom[:3, :3].T + self.map_from_odom[:3, 3]


@dataclass
class PriorCheck:
    """Median disagreement of the prior with ICP on the directions the scans constrain."""

    median_m: float
    """Median over the last DISAGREEMENT_WINDOW scans, metres."""
    contradicts: bool
    """True once a full window's median exceeds DISAGREEMENT_WARN_M (check the extrinsic / prior frame)."""


@dataclass
class AnchoredPose:
    """A base_link pose in every frame the node publishes."""

    stamp_ns: int
    map_base: np.ndarray
    """4x4 base_link pose in the map (/icp/odom)."""
    map_lidar: np.ndarray
    """4x4 lidar pose in the map."""
    odom_base: np.ndarray
    """4x4 REP-105 odom <- base_link."""
    map_odom: np.ndarray
    """4x4 REP-105 map <- odom."""
    covariance: np.ndarray
    """6x6 pose covariance (x y z m^2, roll pitch yaw rad^2)."""


@dataclass
class TrackedPose(AnchoredPose):
    """The pose of a registered scan."""

    scan: OdometryResult
    """The odometry result the pose comes from."""
    world_points: np.ndarray
    """[N x 3] deskewed scan in the map frame."""
    prior_check: PriorCheck | None
    """The disagreement check, None when the scan had no prior."""


@dataclass
class CoastedPose(AnchoredPose):
    """A pose carried forward on the prior's motion while no scan arrives."""

    since_scan_s: float
    """Time from the last registered scan to this pose, seconds (>= 0)."""


class AnchoredOdometry:
    """LidarOdometry expressed in the map frame, with the pose priors it is given.

    While scans are missing, `coast(stamp)` carries the last scan's pose forward on the prior's
    motion since that scan (pose = C * prior, C = pose * prior^-1 at the last scan with a prior),
    with a covariance growing linearly in time; the next scan starts its ICP from that pose.
    """

    def __init__(self, config: OdometryConfig, degeneracy_config: DegeneracyConfig, base_to_lidar: np.ndarray) -> None:
        self.config = config
        self.odometry = LidarOdometry(config, degeneracy_config)
        self.anchor = MapAnchor(base_to_lidar)
        self.priors: StampedBuffer[np.ndarray] = StampedBuffer(PRIOR_CAPACITY)
        self._disagreement: deque[float] = deque(maxlen=DISAGREEMENT_WINDOW)
        self._rng = np.random.default_rng(0)
        self.reset()

    def reset(self) -> None:
        """Forget the map, the anchor, the priors and the coasting state (a looped replay)."""
        self.odometry.reset()
        self.anchor.map_from_odom = None
        self.priors.clear()
        self._disagreement.clear()
        self._correction = np.eye(4)  # lidar pose * prior^-1 (odometry frame) at the last scan with a prior
        self._last_scan: tuple[int, np.ndarray] | None = None  # (stamp ns, covariance) of the last scan
        self._coasted: np.ndarray | None = None  # the last coasted lidar pose (odometry frame)

    @property
    def has_map(self) -> bool:
        return self.anchor.map_from_odom is not None and self.odometry.frames > 0

    @property
    def coasting(self) -> bool:
        """True from a coasted pose until the next registered scan."""
        return self._coasted is not None

    def add_prior(self, stamp_ns: int, map_base: np.ndarray) -> None:
        """A map <- base_link pose prior (finite 4x4)."""
        self.priors.add(stamp_ns, map_base)

    def register(self, stamp_ns: int, points: np.ndarray, times: np.ndarray | None) -> TrackedPose:
        """Register a scan (lidar frame, per-point times or None); raises CloudError for too few points."""
        prior_map = self.priors.nearest(stamp_ns, self.config.prior_max_age_s)
        self.anchor.anchor(prior_map)
        prior = self.anchor.prior_in_odom(prior_map) if prior_map is not None else None
        if self._coasted is not None:
            self.odometry.seed(self._correction @ prior if prior is not None else self._coasted)
        result = self.odometry.register_frame(points, times, prior=prior)
        check = self._check_prior(prior, result) if prior is not None else None
        if prior is not None:
            self._correction = result.pose @ np.linalg.inv(prior)
        covariance = pose_covariance(result)
        self._last_scan, self._coasted = (stamp_ns, covariance), None
        map_lidar = self.anchor.map_lidar(result.pose)
        return TrackedPose(
            **self._frames(stamp_ns, result.pose, map_lidar, covariance),
            scan=result,
            world_points=result.deskewed @ map_lidar[:3, :3].T + map_lidar[:3, 3],
            prior_check=check,
        )

    def coast(self, stamp_ns: int) -> CoastedPose | None:
        """The pose at `stamp_ns` from the prior's motion since the last scan, None without a map or
        without a prior within prior_max_age_s of the stamp."""
        prior_map = self.priors.nearest(stamp_ns, self.config.prior_max_age_s)
        if not self.has_map or prior_map is None or self._last_scan is None:
            return None
        pose = self._correction @ self.anchor.prior_in_odom(prior_map)
        self._coasted = pose
        since_s = max(stamp_ns - self._last_scan[0], 0) / 1e9
        rates = np.r_[np.full(3, self.config.coast_position_rate), np.full(3, self.config.coast_rotation_rate)]
        covariance = np.clip(self._last_scan[1] + np.diag(rates * since_s), -1e6, 1e6)
        map_lidar = self.anchor.map_lidar(pose)
        return CoastedPose(**self._frames(stamp_ns, pose, map_lidar, covariance), since_scan_s=since_s)

    def _frames(self, stamp_ns: int, pose: np.ndarray, map_lidar: np.ndarray, covariance: np.ndarray) -> dict:
        return {
            "stamp_ns": stamp_ns,
            "map_base": self.anchor.map_base(map_lidar),
            "map_lidar": map_lidar,
            "odom_base": self.anchor.odom_base(pose),
            "map_odom": self.anchor.map_odom(),
            "covariance": covariance,
        }

    def _check_prior(self, prior: np.ndarray, result: OdometryResult) -> PriorCheck:
        metres, _ = degeneracy.prior_disagreement(result.icp_pose, prior, result.degeneracy)
        self._disagreement.append(metres)
        median = float(np.median(self._disagreement))
        full = len(self._disagreement) == DISAGREEMENT_WINDOW
        return PriorCheck(median_m=median, contradicts=full and median > DISAGREEMENT_WARN_M)

    def map_cloud(self, max_points: int | None = None) -> np.ndarray:
        """[N x 3] local map in the map frame; a seeded random subset of at most max_points."""
        local = self.odometry.local_map()
        if max_points is not None and len(local) > max_points:
            local = local[self._rng.choice(len(local), max_points, replace=False)]
        return self.anchor.to_map(local)
