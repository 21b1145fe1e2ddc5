"""Typed configuration of the ICP aligner: preprocessing, local refinement, global initialisation,
degeneracy detection, LiDAR odometry and the node. The node's ROS parameters are IcpNodeConfig.USER_PARAMETERS
(ros_ws/config/icp.yaml); a profile (flat dotted names, e.g. ``registration.refine.max_iterations``) sets the rest."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Literal

from seafuse_common.config import require
from seafuse_common.profiles import UserParameters, yaml_profiles

PROFILES = Path(__file__).resolve().parent / "profiles"
"""Folder of the shipped ICP profiles: `profile: NAME` reads NAME.yaml there (none ships)."""


@dataclass
class PreprocessConfig:
    """Cleaning and down-sampling applied to every cloud before registration (paper 002, Sec. 3)."""

    voxel_size: float = 0.25
    """Voxel size of the down-sampled clouds used by the local refinement, metres."""
    remove_outliers: bool = True
    """Apply statistical outlier removal after down-sampling."""
    outlier_neighbors: int = 8
    """Neighbours used by the statistical outlier removal, >= 2."""
    outlier_std_ratio: float = 2.5
    """Points farther than mean + ratio * std of the neighbour distance are dropped."""
    normal_radius: float = 0.75
    """Search radius of the normal estimation, metres."""
    normal_max_nn: int = 20
    """Maximum neighbours of the normal estimation."""
    min_points: int = 20
    """Clouds with fewer valid points after preprocessing are rejected."""

    def validate(self) -> None:
        require(self.voxel_size > 0, "registration.preprocess.voxel_size must be > 0")
        require(self.outlier_neighbors >= 2, "registration.preprocess.outlier_neighbors must be >= 2")
        require(self.outlier_std_ratio > 0, "registration.preprocess.outlier_std_ratio must be > 0")
        require(self.normal_radius > 0, "registration.preprocess.normal_radius must be > 0")
        require(self.normal_max_nn >= 3, "registration.preprocess.normal_max_nn must be >= 3")
        require(self.min_points >= 6, "registration.preprocess.min_points must be >= 6")


@dataclass
class RefineConfig:
    """Point-to-plane Gauss-Newton refinement with a robust kernel (IRLS)."""

    max_correspondence_distance: float = 1.0
    """Correspondences farther than this are ignored; also the inlier threshold of fitness/RMSE, metres."""
    max_iterations: int = 30
    """Maximum Gauss-Newton iterations."""
    kernel: Literal["tukey", "huber", "cauchy", "none"] = "huber"
    """Robust kernel on the point-to-plane residual."""
    kernel_scale: float = 0.5
    """Scale of the robust kernel, metres."""
    convergence_mse: float = 1e-6
    """Stop when the mean squared residual changes by less than this, m^2."""
    convergence_pose: float = 1e-5
    """Stop when the pose update (translation m + rotation rad) is smaller than this."""
    coarse_points: int = 1500
    """First stage on this many seeded random source points, then a final stage on all (0 = one stage)."""
    seed: int = 0
    """Seed of the coarse-stage subset."""
    lookup_resolution: float = 0.125
    """Cell of the approximate-neighbour grid on a reused target (all but the exact iterations), m; 0 = exact only."""
    lookup_max_cells: int = 8_000_000
    """Upper bound on that grid's cells (4 bytes each): a larger target gets coarser cells."""
    exact_iterations: int = 2
    """Final Gauss-Newton iterations on exact KD-tree neighbours after the grid ones, at most; >= 1."""
    lookup_convergence_pose: float = 1e-3
    """Pose-update convergence threshold of the grid iterations, metres + radians."""

    def validate(self) -> None:
        require(self.lookup_resolution >= 0, "registration.refine.lookup_resolution must be >= 0")
        require(self.lookup_max_cells >= 1, "registration.refine.lookup_max_cells must be >= 1")
        require(self.exact_iterations >= 1, "registration.refine.exact_iterations must be >= 1")
        require(self.lookup_convergence_pose >= 0, "registration.refine.lookup_convergence_pose must be >= 0")
        require(self.max_correspondence_distance > 0, "registration.refine.max_correspondence_distance must be > 0")
        require(self.max_iterations >= 1, "registration.refine.max_iterations must be >= 1")
        require(self.kernel_scale > 0, "registration.refine.kernel_scale must be > 0")
        require(self.convergence_mse >= 0, "registration.refine.convergence_mse must be >= 0")
        require(self.convergence_pose >= 0, "registration.refine.convergence_pose must be >= 0")
        require(self.coarse_points >= 0, "registration.refine.coarse_points must be >= 0")


@dataclass
class GlobalInitConfig:
    """Global initialisation (FPFH features + FGR or RANSAC, Open3D) when the prior is missing or poor."""

    mode: Literal["auto", "always", "never"] = "auto"
    """auto: only when there is no prior or the local result is poor; always; never."""
    method: Literal["fgr", "ransac"] = "fgr"
    """Feature-matching solver: Fast Global Registration or RANSAC."""
    voxel_size: float = 0.75
    """Voxel size of the coarse clouds on which features are computed, metres."""
    feature_radius: float = 3.75
    """FPFH feature radius, metres (about 5 voxels)."""
    max_correspondence_distance: float = 1.1
    """Inlier distance of the global solver, metres."""
    ransac_iterations: int = 20000
    """Maximum RANSAC iterations (method ransac)."""
    min_fitness: float = 0.85
    """A local result with lower fitness counts as poor and triggers the global fallback, in [0, 1]."""
    seed: int = 0
    """Seed of Open3D's random generator (RANSAC / FGR sampling) for deterministic results."""

    def validate(self) -> None:
        require(self.voxel_size > 0, "registration.global_init.voxel_size must be > 0")
        require(self.feature_radius > self.voxel_size, "registration.global_init.feature_radius must exceed voxel_size")
        require(
            self.max_correspondence_distance > 0, "registration.global_init.max_correspondence_distance must be > 0"
        )
        require(self.ransac_iterations >= 1, "registration.global_init.ransac_iterations must be >= 1")
        require(0 <= self.min_fitness <= 1, "registration.global_init.min_fitness must be in [0, 1]")


@dataclass
class DegeneracyConfig:
    """Degeneracy test on the eigenvalues of the point-to-plane Hessian J^T J (registration and odometry)."""

    eigen_ratio_threshold: float = 0.1
    """A direction is unconstrained when its eigenvalue / largest eigenvalue is below this, in (0, 1)."""
    length_scale: float = 0.0
    """Length that makes rotations comparable to translations (rad -> m); 0 = RMS radius of the cloud."""

    def validate(self) -> None:
        require(0 < self.eigen_ratio_threshold < 1, "registration.degeneracy.eigen_ratio_threshold must be in (0, 1)")
        require(self.length_scale >= 0, "registration.degeneracy.length_scale must be >= 0")


@dataclass
class RegistrationConfig:
    """Cloud-to-cloud registration: preprocessing, initialisation, refinement, degeneracy."""

    preprocess: PreprocessConfig = field(default_factory=PreprocessConfig)
    refine: RefineConfig = field(default_factory=RefineConfig)
    global_init: GlobalInitConfig = field(default_factory=GlobalInitConfig)
    degeneracy: DegeneracyConfig = field(default_factory=DegeneracyConfig)


@dataclass
class OdometryConfig:
    """Scan-to-map LiDAR odometry on KISS-ICP (its own config, mapped 1:1)."""

    max_range: float = 100.0
    """Points farther than this from the sensor are dropped, metres."""
    min_range: float = 1.0
    """Points closer than this are dropped (the platform itself), metres."""
    deskew: bool = True
    """Motion-compensate each scan from the per-point time field t (constant velocity)."""
    crop_below_z: float = -1000.0
    """Drop points below this height in the sensor frame (water returns on a USV), metres; -1000 = keep all."""
    voxel_size: float = 0.0
    """Voxel size of the local map, metres; 0 = max_range / 100 (KISS-ICP default)."""
    max_points_per_voxel: int = 20
    """Points kept per map voxel."""
    initial_threshold: float = 2.0
    """Initial adaptive correspondence threshold, metres."""
    min_motion_th: float = 0.1
    """Minimum motion before the adaptive threshold is updated, metres."""
    max_num_iterations: int = 500
    """Maximum ICP iterations per scan."""
    convergence_criterion: float = 1e-4
    """ICP stops when the update is smaller than this."""
    max_num_threads: int = 2
    """Threads used by KISS-ICP (0 = all cores)."""
    fuse_prior: bool = True
    """Replace the unconstrained directions of a degenerate estimate by the pose prior."""
    degeneracy_max_points: int = 4000
    """Points (random, seeded) used to build the degeneracy Hessian of a scan."""
    normal_radius_voxels: float = 10.0
    """Normal search radius of the degeneracy Hessian, in map voxels, > 0."""
    normal_max_nn: int = 30
    """Maximum neighbours of that normal estimation."""
    prior_max_age_s: float = 0.2
    """A pose prior older than this relative to the scan is not used, seconds."""
    coast_position_rate: float = 0.05
    """Position variance added per second of coasting on the prior (no scans), m^2/s; >= 0."""
    coast_rotation_rate: float = 1e-4
    """Rotation variance added per second of coasting on the prior, rad^2/s; >= 0."""

    def validate(self) -> None:
        require(self.max_range > self.min_range >= 0, "odometry.max_range must be > odometry.min_range >= 0")
        require(self.voxel_size >= 0, "odometry.voxel_size must be >= 0")
        require(self.max_points_per_voxel >= 1, "odometry.max_points_per_voxel must be >= 1")
        require(self.initial_threshold > 0, "odometry.initial_threshold must be > 0")
        require(self.max_num_iterations >= 1, "odometry.max_num_iterations must be >= 1")
        require(self.convergence_criterion > 0, "odometry.convergence_criterion must be > 0")
        require(self.max_num_threads >= 0, "odometry.max_num_threads must be >= 0")
        require(self.degeneracy_max_points >= 50, "odometry.degeneracy_max_points must be >= 50")
        require(self.normal_radius_voxels > 0, "odometry.normal_radius_voxels must be > 0")
        require(self.normal_max_nn >= 3, "odometry.normal_max_nn must be >= 3")
        require(self.prior_max_age_s > 0, "odometry.prior_max_age_s must be > 0")
        require(self.coast_position_rate >= 0, "odometry.coast_position_rate must be >= 0")
        require(self.coast_rotation_rate >= 0, "odometry.coast_rotation_rate must be >= 0")


@dataclass
class IcpConfig:
    """The ICP aligner's algorithm configuration."""

    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    odometry: OdometryConfig = field(default_factory=OdometryConfig)


@dataclass
class IcpNodeConfig(IcpConfig):
    """ICP node: the algorithm config plus topic wiring and output rates; USER_PARAMETERS are its ROS parameters,
    a profile sets the rest (`registration.*`, `odometry.*` but the thread count)."""

    USER_PARAMETERS: ClassVar[UserParameters] = UserParameters(
        names=(
            "scan_topic", "cloud_in_topic", "prior_type", "prior_topic", "base_to_lidar", "sensors_file",
            "local_map_period_s", "local_map_max_points", "map_frame", "odom_frame", "base_frame", "publish_tf",
            "odometry.max_num_threads",
        ),
        load=yaml_profiles(PROFILES, "icp profile"),
    )  # fmt: skip

    scan_topic: str = "/lidar/points"
    """LiDAR scans (sensor_msgs/PointCloud2, frame lidar) the odometry registers."""
    cloud_in_topic: str = "/icp/cloud_in"
    """Clouds (PointCloud2, map frame) registered onto the LiDAR map, e.g. the trainer's /recon/cloud."""
    prior_type: Literal["odometry", "pose", "none"] = "odometry"
    """Pose prior message type on prior_topic: nav_msgs/Odometry, geometry_msgs/PoseStamped, or none."""
    prior_topic: str = "/nav/odom"
    """Topic of the GNSS/IMU pose prior (map -> base_link)."""
    base_to_lidar: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    """Extrinsic base_link -> lidar, 4x4 row-major (p_base = T * p_lidar), from sensors.yaml."""
    sensors_file: str = ""
    """The rig's sensors.yaml; when set, base_to_lidar is its frames.lidar.base_link_to_sensor instead."""
    local_map_period_s: float = 1.0
    """Minimum interval between two /icp/local_map publications, seconds."""
    local_map_max_points: int = 50000
    """At most this many map points are published (seeded random subset)."""
    map_frame: str = "map"
    """frame_id of /icp/odom, the registered scans and the local map (REP-105 map: the first prior's frame)."""
    odom_frame: str = "odom"
    """REP-105 odom frame of /tf: map -> odom (the map alignment) -> base_link (the odometry)."""
    base_frame: str = "base_link"
    """child_frame_id of /icp/odom and of the odom -> base_link transform."""
    publish_tf: bool = True
    """Publish map -> odom and odom -> base_link on /tf with every scan."""
    profile: str = ""
    """Profile of the other fields over the defaults: a YAML path, a file in ros_ws/config or a name in PROFILES."""

    def validate(self) -> None:
        require(len(self.base_to_lidar) == 16, "base_to_lidar must have 16 values (4x4 row-major)")
        require(self.scan_topic.startswith("/") and self.cloud_in_topic.startswith("/"), "topics must be absolute")
        frames = (self.map_frame, self.odom_frame, self.base_frame)
        require(all(frames) and len(set(frames)) == 3, "map_frame, odom_frame and base_frame must differ")
        require(self.local_map_period_s >= 0, "local_map_period_s must be >= 0")
        require(self.local_map_max_points >= 1, "local_map_max_points must be >= 1")
