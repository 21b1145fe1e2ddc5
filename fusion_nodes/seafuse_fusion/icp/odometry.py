"""Scan-to-map LiDAR odometry on KISS-ICP, with degeneracy detection and pose-prior fusion.

KISS-ICP (a dependency) does the work: deskewing from per-point time, voxel down-sampling,
adaptive correspondence threshold, robust point-to-point ICP against its voxel-hash local map.
We only add a step between the ICP and the map update: build the point-to-plane Hessian of the
registered scan, and where it is degenerate (a flat tidal flat, open water) replace the
unconstrained directions by the GNSS/IMU prior before the map and the motion model see the pose.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from kiss_icp.config import KISSConfig
from kiss_icp.config.config import AdaptiveThresholdConfig, DataConfig, MappingConfig
from kiss_icp.config.config import RegistrationConfig as KissRegistrationConfig
from kiss_icp.kiss_icp import KissICP
from kiss_icp.preprocess import Preprocessor

from seafuse_fusion.icp import degeneracy
from seafuse_fusion.icp.config import DegeneracyConfig, OdometryConfig
from seafuse_fusion.icp.preprocess import CloudError, estimate_normals, to_o3d


def kiss_config(config: OdometryConfig) -> KISSConfig:
    """Map our OdometryConfig 1:1 onto KISS-ICP's own config."""
    voxel = config.voxel_size or config.max_range / 100.0
    return KISSConfig(
        data=DataConfig(max_range=config.max_range, min_range=config.min_range, deskew=config.deskew),
        mapping=MappingConfig(voxel_size=voxel, max_points_per_voxel=config.max_points_per_voxel),
        registration=KissRegistrationConfig(
            max_num_iterations=config.max_num_iterations,
            convergence_criterion=config.convergence_criterion,
            max_num_threads=config.max_num_threads,
        ),
        adaptive_threshold=AdaptiveThresholdConfig(
            initial_threshold=config.initial_threshold, min_motion_th=config.min_motion_th
        ),
    )


@dataclass
class OdometryResult:
    """One registered scan."""

    pose: np.ndarray
    """4x4 pose of the sensor at this scan in the odometry frame (the first scan's sensor frame)."""
    icp_pose: np.ndarray
    """4x4 pose straight from KISS-ICP, before prior fusion."""
    deskewed: np.ndarray
    """[N x 3] motion-compensated scan in the sensor frame."""
    source: np.ndarray
    """[M x 3] down-sampled points that were registered, sensor frame."""
    degeneracy: degeneracy.DegeneracyReport
    fused: bool
    """True when the prior replaced the unconstrained directions."""
    threshold: float
    """Adaptive correspondence threshold (sigma) used, metres (max distance 3 sigma)."""
    runtime_s: float


class DegeneracyAwareKissICP(KissICP):
    """KissICP with a hook between registration and the map update (same algorithm otherwise)."""

    def __init__(self, config: KISSConfig, *, degeneracy_config: DegeneracyConfig, odometry: OdometryConfig):
        super().__init__(config)
        self._degeneracy_config = degeneracy_config
        self._odometry = odometry
        self._rng = np.random.default_rng(0)
        # Without usable per-point times KISS-ICP's deskew divides by a zero time span (NaN pose,
        # then an abort inside Sophus): such scans go through a preprocessor with deskew off.
        data = config.data
        self._plain_preprocessor = Preprocessor(
            data.max_range, data.min_range, False, config.registration.max_num_threads
        )

    def register_frame_with_prior(self, frame, timestamps: np.ndarray | None, prior: np.ndarray | None):
        """KissICP.register_frame plus degeneracy analysis and prior fusion; timestamps None = no
        deskew. Returns (deskewed frame, source, icp pose, fused pose, report, sigma)."""
        if timestamps is None:
            frame = self._plain_preprocessor.preprocess(frame, np.zeros(len(frame)), self.last_delta)
        else:
            frame = self.preprocessor.preprocess(frame, timestamps, self.last_delta)
        source, frame_downsample = self.voxelize(frame)
        sigma = self.adaptive_threshold.get_threshold()
        initial_guess = self.last_pose @ self.last_delta
        icp_pose = self.registration.align_points_to_map(
            points=source,
            voxel_map=self.local_map,
            initial_guess=initial_guess,
            max_correspondance_distance=3 * sigma,
            kernel=sigma,
        )
        report = self._analyse(source, icp_pose)
        new_pose = icp_pose
        if report.degenerate and prior is not None and self._odometry.fuse_prior and not self.local_map.empty():
            new_pose = degeneracy.fuse_prior(icp_pose, prior, report)
        self.adaptive_threshold.update_model_deviation(np.linalg.inv(initial_guess) @ new_pose)
        self.local_map.update(frame_downsample, new_pose)
        self.last_delta = np.linalg.inv(self.last_pose) @ new_pose
        self.last_pose = new_pose
        return frame, source, icp_pose, new_pose, report, float(sigma)

    def _analyse(self, source: np.ndarray, pose: np.ndarray) -> degeneracy.DegeneracyReport:
        """Point-to-plane Hessian of the registered scan, with the scan's own normals (world frame).

        The scan's normals stand in for the map's: ICP can only be constrained by geometry the
        scan sees, and this avoids a KD-tree over the whole map every frame.
        """
        points = source
        if len(points) > self._odometry.degeneracy_max_points:
            points = points[self._rng.choice(len(points), self._odometry.degeneracy_max_points, replace=False)]
        world = points @ pose[:3, :3].T + pose[:3, 3]
        cloud = to_o3d(world)
        voxel = self.config.mapping.voxel_size
        cfg = self._odometry
        estimate_normals(cloud, radius=cfg.normal_radius_voxels * voxel, max_nn=cfg.normal_max_nn)
        normals = np.asarray(cloud.normals)
        ok = np.isfinite(normals).all(axis=1) & (np.linalg.norm(normals, axis=1) > 0.5)
        return degeneracy.analyse(world[ok], normals[ok], self._degeneracy_config)


class LidarOdometry:
    """Scan-to-map odometry; feed scans in time order, reset() when time jumps back."""

    def __init__(self, config: OdometryConfig | None = None, degeneracy_config: DegeneracyConfig | None = None):
        self.config = config or OdometryConfig()
        self.degeneracy_config = degeneracy_config or DegeneracyConfig()
        self.reset()

    def reset(self) -> None:
        """Forget the map and the motion model (a looped replay, a relocalisation)."""
        self._kiss = DegeneracyAwareKissICP(
            kiss_config(self.config), degeneracy_config=self.degeneracy_config, odometry=self.config
        )
        self.frames = 0

    def seed(self, pose: np.ndarray) -> None:
        """Restart the motion model at `pose` (4x4 sensor pose, odometry frame) with zero velocity:
        the next scan's ICP starts there (after a gap in the scans, from the coasted pose)."""
        self._kiss.last_pose = np.array(pose, dtype=np.float64)
        self._kiss.last_delta = np.eye(4)

    @property
    def pose(self) -> np.ndarray:
        return self._kiss.last_pose.copy()

    def local_map(self) -> np.ndarray:
        """[N x 3] points of the local voxel map, odometry frame."""
        return self._kiss.local_map.point_cloud()

    def register_frame(
        self, points: np.ndarray, timestamps: np.ndarray | None = None, *, prior: np.ndarray | None = None
    ) -> OdometryResult:
        """Register a scan [N x 3] (sensor frame) with per-point times [N] (any unit/offset; KISS-ICP
        normalises them); prior is the 4x4 sensor pose in the odometry frame, if known."""
        start = time.perf_counter()
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise CloudError(f"points must be [N x 3], got {points.shape}")
        ok = np.isfinite(points).all(axis=1) & (points[:, 2] >= self.config.crop_below_z)
        ts = np.zeros(len(points)) if timestamps is None else np.asarray(timestamps, dtype=np.float64).reshape(-1)
        if ts.shape[0] != points.shape[0]:
            raise CloudError(f"{ts.shape[0]} timestamps for {points.shape[0]} points")
        points, ts = points[ok], ts[ok]
        if len(points) < 50:
            raise CloudError(f"scan has {len(points)} valid points, need at least 50")
        if not self.config.deskew or not np.isfinite(ts).all() or np.ptp(ts) <= 0:
            ts = None
        frame, source, icp_pose, pose, report, sigma = self._kiss.register_frame_with_prior(points, ts, prior)
        self.frames += 1
        return OdometryResult(
            pose=pose.copy(),
            icp_pose=icp_pose.copy(),
            deskewed=frame,
            source=source,
            degeneracy=report,
            fused=not np.allclose(pose, icp_pose),
            threshold=sigma,
            runtime_s=time.perf_counter() - start,
        )
