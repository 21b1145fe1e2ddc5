"""Typed configuration of the reconstruction trainer (one dataclass per component).

Nested dataclasses give dotted names (``field.mode``, ``loss.depth_weight``) used alike by the profile
YAMLs (`profiles/`, the node's `profile` parameter) and the offline CLI.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dc_field
from pathlib import Path
from typing import Any, Literal

from seafuse_common.config import require
from seafuse_common.profiles import read_profile


@dataclass
class FieldConfig:
    """Hash-grid field (Instant-NGP) with tiny MLP heads."""

    mode: Literal["density", "sdf"] = "density"
    """Geometry representation: NeRF volume density or NeuS-style signed distance."""
    num_levels: int = 8
    """Number of hash-grid resolution levels L."""
    features_per_level: int = 2
    """Features per level F."""
    log2_hashmap_size: int = 15
    """log2 of the hash table size T per level."""
    base_resolution: int = 16
    """Coarsest grid resolution N_min."""
    max_resolution: int = 256
    """Finest grid resolution N_max."""
    hidden_dim: int = 64
    """Width of the geometry and colour MLPs."""
    geo_feat_dim: int = 15
    """Geometry feature size passed to the appearance heads."""
    appearance_dim: int = 0
    """Per-image appearance embedding size (0 disables it)."""
    ambient_head: bool = True
    """Second appearance head for the LiDAR ambient (near-IR) image on the shared geometry."""
    water: bool = False
    """Water medium: per-channel attenuation and backscatter (underwater scenes)."""
    init_sharpness: float = 20.0
    """Initial NeuS sharpness s of Phi_s(z) = sigmoid(s z) (learnable)."""
    mixed_precision: bool = True
    """MLPs (SDF: colour heads only) in bfloat16 where the device has it natively (CUDA, AVX512-BF16, AMX)."""

    def validate(self) -> None:
        require(self.num_levels >= 1, "field.num_levels must be >= 1")
        require(self.features_per_level >= 1, "field.features_per_level must be >= 1")
        require(10 <= self.log2_hashmap_size <= 24, "field.log2_hashmap_size must be in [10, 24]")
        require(self.base_resolution >= 2, "field.base_resolution must be >= 2")
        require(self.max_resolution >= self.base_resolution, "field.max_resolution must be >= base_resolution")
        require(self.hidden_dim >= 8, "field.hidden_dim must be >= 8")
        require(self.geo_feat_dim >= 1, "field.geo_feat_dim must be >= 1")
        require(self.appearance_dim >= 0, "field.appearance_dim must be >= 0")
        require(self.init_sharpness > 0, "field.init_sharpness must be > 0")


@dataclass
class SamplerConfig:
    """Ray sampling with occupancy-grid empty-space skipping."""

    num_samples: int = 48
    """Stratified samples per ray between the near and far bounds."""
    occupancy_resolution: int = 64
    """Cells per axis of the occupancy grid."""
    occupancy_threshold: float = 0.01
    """A cell stays occupied while its (EMA) opacity over one step exceeds this."""
    occupancy_update_every: int = 8
    """Update the occupancy grid every this many steps."""
    occupancy_warmup: int = 8
    """Steps before empty-space skipping starts (the grid starts all occupied)."""
    cone: bool = False
    """Cone sampling with integrated positional encoding (mip-NeRF IPE, paper 004 eq. 5)."""

    def validate(self) -> None:
        require(self.num_samples >= 4, "sampler.num_samples must be >= 4")
        require(self.occupancy_resolution >= 4, "sampler.occupancy_resolution must be >= 4")
        require(0 <= self.occupancy_threshold < 1, "sampler.occupancy_threshold must be in [0, 1)")
        require(self.occupancy_update_every >= 1, "sampler.occupancy_update_every must be >= 1")
        require(self.occupancy_warmup >= 0, "sampler.occupancy_warmup must be >= 0")


@dataclass
class LossConfig:
    """Loss weights (paper 000 eq. 8, paper 004 eq. 12)."""

    depth_weight: float = 0.1
    """Weight of the LiDAR / depth-map loss (L1 on ray termination distance, relative to scene scale)."""
    eikonal_weight: float = 0.05
    """Weight of the Eikonal loss (|grad phi| - 1)^2 in SDF mode."""
    sdf_depth_weight: float = 3.0
    """Weight of the SDF prior at measured points (0 at the hit, > 0 before it), relative to scene scale; 0 = off."""
    free_space_weight: float = 3.0
    """Weight of a free-space SDF sample per measured ray, uniform between sensor and hit, >= 0; 0 = off."""
    ambient_weight: float = 0.5
    """Weight of the LiDAR ambient image loss."""
    chamfer_weight: float = 5.0
    """Weight of the Chamfer loss of consecutive measured clouds (paper 004 eq. 11), >= 0; 0 = off."""
    chamfer_points: int = 1024
    """Measured points per frame used by the Chamfer loss (a fixed random subset when it has more)."""
    chamfer_pairs: int = 2
    """Consecutive frame pairs (in stamp order) drawn per step for the Chamfer loss."""
    chamfer_point_to_plane: bool = True
    """Chamfer residual: distance to the neighbour's tangent plane (True) or to the neighbour (False, paper 004)."""

    def validate(self) -> None:
        for name in ("depth_weight", "eikonal_weight", "sdf_depth_weight", "free_space_weight", "ambient_weight",
                     "chamfer_weight"):  # fmt: skip
            require(getattr(self, name) >= 0, f"loss.{name} must be >= 0")
        require(self.chamfer_points >= 8, "loss.chamfer_points must be >= 8")
        require(self.chamfer_pairs >= 1, "loss.chamfer_pairs must be >= 1")


@dataclass
class PoseConfig:
    """Joint per-frame SE(3) pose refinement (paper 004)."""

    refine: bool = False
    """Optimise a per-frame se(3) correction together with the field."""
    lr: float = 1e-3
    """Learning rate of the pose corrections (rotation in radians, translation in units of the scene box's largest side)."""
    coarse_to_fine_steps: int = 300
    """Steps over which the hash levels are enabled coarse to fine (BARF-style); 0 disables."""
    warmup_steps: int = 0
    """Steps before the poses start to move (the field first fits them), >= 0."""
    decay_steps: int = 1000
    """Steps after the warm-up over which the pose rate decays from lr to lr_final, >= 0; 0 = constant."""
    lr_final: float = 1e-5
    """Pose learning rate at the end of the decay."""

    def lr_at(self, step: int) -> float:
        """Pose learning rate at this optimisation step."""
        if step < self.warmup_steps:
            return 0.0
        if self.decay_steps <= 0:
            return self.lr
        progress = min(1.0, (step - self.warmup_steps) / self.decay_steps)
        return self.lr * (self.lr_final / self.lr) ** progress

    def validate(self) -> None:
        require(self.lr > 0, "pose.lr must be > 0")
        require(self.coarse_to_fine_steps >= 0, "pose.coarse_to_fine_steps must be >= 0")
        require(self.warmup_steps >= 0, "pose.warmup_steps must be >= 0")
        require(self.decay_steps >= 0, "pose.decay_steps must be >= 0")
        if self.decay_steps:
            require(0 < self.lr_final <= self.lr, "pose.lr_final must be in (0, pose.lr] when pose.decay_steps > 0")


@dataclass
class FrameSelectConfig:
    """Frame selection: blur / noise scoring and keyframes by pose novelty (paper 001)."""

    min_sharpness_ratio: float = 0.4
    """Reject a frame whose Laplacian variance is below this fraction of the running median."""
    max_noise: float = 12.0
    """Reject a frame whose estimated noise sigma (grey levels) exceeds this."""
    min_translation_m: float = 0.3
    """A frame becomes a keyframe when it is this far from every keyframe ..."""
    min_rotation_deg: float = 8.0
    """... or rotated by this much from the nearest one."""
    max_keyframes: int = 200
    """Keyframe buffer capacity; the least novel keyframe is dropped when full."""
    holdout_every: int = 8
    """Every n-th keyframe is held out for evaluation (0: none)."""
    box_margin: float = 0.5
    """Measured scene box: margin on each side as a fraction of the measured extent, >= 0."""
    box_regrow_outside: float = 0.2
    """Fraction of a keyframe's points outside the scene box that makes the model regrow its box, [0, 1]; 1 = never."""

    def validate(self) -> None:
        require(0 <= self.min_sharpness_ratio < 1, "frames.min_sharpness_ratio must be in [0, 1)")
        require(self.max_noise > 0, "frames.max_noise must be > 0")
        require(self.min_translation_m >= 0, "frames.min_translation_m must be >= 0")
        require(self.min_rotation_deg >= 0, "frames.min_rotation_deg must be >= 0")
        require(self.max_keyframes >= 2, "frames.max_keyframes must be >= 2")
        require(self.holdout_every >= 0, "frames.holdout_every must be >= 0")
        require(self.box_margin >= 0, "frames.box_margin must be >= 0")
        require(0 <= self.box_regrow_outside <= 1, "frames.box_regrow_outside must be in [0, 1]")


@dataclass
class ReconConfig:
    """The whole reconstruction trainer."""

    field: FieldConfig = dc_field(default_factory=FieldConfig)
    sampler: SamplerConfig = dc_field(default_factory=SamplerConfig)
    loss: LossConfig = dc_field(default_factory=LossConfig)
    pose: PoseConfig = dc_field(default_factory=PoseConfig)
    frames: FrameSelectConfig = dc_field(default_factory=FrameSelectConfig)
    batch_rays: int = 1024
    """Rays per optimisation step."""
    lr: float = 1e-2
    """Adam learning rate of the field."""
    seed: int = 0
    """Seed of torch / numpy for reproducible training."""
    threads: int = 2
    """torch CPU threads."""
    eval_chunk: int = 4096
    """Rays per chunk when rendering whole images."""
    mesh_resolution: int = 96
    """Grid cells per axis for marching tetrahedra."""
    mesh_visibility_cull: bool = True
    """Keep only mesh faces that some training pixel's ray hits first (drops surfaces no image sees)."""
    export_voxel_m: float = 0.02
    """Voxel size of the exported surface cloud, metres (paper 002)."""

    def validate(self) -> None:
        require(self.batch_rays >= 16, "batch_rays must be >= 16")
        require(self.lr > 0, "lr must be > 0")
        require(self.threads >= 1, "threads must be >= 1")
        require(self.eval_chunk >= 64, "eval_chunk must be >= 64")
        require(self.mesh_resolution >= 8, "mesh_resolution must be >= 8")
        require(self.export_voxel_m > 0, "export_voxel_m must be > 0")


PROFILES = Path(__file__).resolve().parent / "profiles"
"""Trainer profiles besides the defaults: YAML files of flat dotted ReconConfig names over the defaults."""


def profile_values(name: str) -> dict[str, Any]:
    """{dotted name: value} of a profile: a name in PROFILES ('full'), a YAML file path, or '' (the defaults: {}).

    Raises:
        ConfigError: unknown profile, unreadable file, or not a flat mapping.
    """
    return read_profile(name, PROFILES, "recon profile")


PRESETS: dict[str, dict[str, Any]] = {
    name: profile_values(name) for name in ("density", "sdf", "sdf_lidar", "full", "bounded")
}
"""Ablation profiles (paper 000 Table 3): density / +SDF / +LiDAR / full; and `bounded` (content inside the box)."""
