"""Typed configuration of the RCF-Free detector (one dataclass per part, docstring per field)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import yaml

from seafuse_common.config import ConfigError, from_flat, require

CLASSES: tuple[str, ...] = ("boat", "buoy", "debris")


@dataclass
class BevPointConfig:
    """BEV-Point radar encoder (paper 003 Sec. 3.2)."""

    range_m: float = 64.0
    """Half side R of the square rasterised area [-R, R]^2 around the radar, metres."""
    size: int = 128
    """Raster resolution S (S x S cells, cell side 2R/S)."""
    sigma: float = 1.5
    """Standard deviation of the Gaussian diffusion kernel, cells."""
    kernel: int = 5
    """Side of the diffusion window, cells (odd)."""
    clip_low_pct: float = 2.0
    """Lower percentile of the per-channel clip normalisation."""
    clip_high_pct: float = 98.0
    """Upper percentile of the per-channel clip normalisation."""
    value_channel: Literal["doppler", "rcs", "both"] = "doppler"
    """Value channel(s) after height and density: |radial velocity| (doppler), reflectivity (rcs, dBsm) or both."""
    mean_values: bool = False
    """Height and value channels as diffusion-weighted means of the points' values (False = sums, which grow with the count)."""
    intensity_field: str = "rcs"
    """Radar point field read as the reflectivity value: rcs (dBsm, simulator) or magnitude (Astyx, uncalibrated)."""

    @property
    def channels(self) -> int:
        """Raster channels: height, density, then one value channel (two for 'both')."""
        return 4 if self.value_channel == "both" else 3

    def validate(self) -> None:
        require(self.range_m > 0, "encoder.range_m must be > 0")
        require(self.size >= 8 and self.size % 8 == 0, "encoder.size must be a multiple of 8, >= 8")
        require(self.sigma > 0, "encoder.sigma must be > 0")
        require(self.kernel >= 1 and self.kernel % 2 == 1, "encoder.kernel must be odd and >= 1")
        require(0 <= self.clip_low_pct < self.clip_high_pct <= 100, "encoder.clip_low_pct < clip_high_pct in [0, 100]")
        require(self.value_channel in ("doppler", "rcs", "both"), "encoder.value_channel: doppler, rcs or both")
        require(self.intensity_field.isidentifier(), "encoder.intensity_field must be a point field name")


@dataclass
class GridConfig:
    """The output BEV grid in base_link: x forward in [0, x_max], y left in [-y_half, y_half]."""

    x_max: float = 64.0
    """Forward extent of the detection area, metres."""
    y_half: float = 32.0
    """Half lateral extent of the detection area, metres."""
    cells_x: int = 32
    """Grid rows (along x)."""
    cells_y: int = 32
    """Grid columns (along y)."""

    @property
    def cell(self) -> float:
        return self.x_max / self.cells_x

    def validate(self) -> None:
        require(self.x_max > 0 and self.y_half > 0, "grid.x_max and grid.y_half must be > 0")
        require(self.cells_x >= 2 and self.cells_y >= 2, "grid.cells_x and grid.cells_y must be >= 2")
        require(
            math.isclose(self.x_max / self.cells_x, 2 * self.y_half / self.cells_y, rel_tol=1e-6),
            "grid cells must be square (x_max / cells_x == 2 y_half / cells_y)",
        )


@dataclass
class ModelConfig:
    """Network sizes and the ablation switches of paper 003 Table 6."""

    image_width: int = 160
    """Network input image width, pixels (the camera image is resized)."""
    image_height: int = 120
    """Network input image height, pixels."""
    channels: int = 48
    """Feature channels of both branches."""
    fv_rows: int = 8
    """Rows of the decoupled front-view (FV) feature map."""
    depth_bins: int = 32
    """Range bins of the image-BEV polar map before resampling to the grid."""
    nominal_hfov_deg: float = 70.0
    """Nominal camera horizontal field of view (co-located mounting assumption, no calibration)."""
    attn_dim: int = 32
    """Query/key width of the BEV cross-attention."""
    attn_pool: int = 1
    """Extra pooling of the cross-attention's queries and keys, cells (1 = queries at the grid, keys 2x pooled)."""
    use_mam: bool = True
    """Mobile Self-Attention Module on the FV features (False = ablation 'without MAM')."""
    fusion: Literal["triple", "concat"] = "triple"
    """'triple' = cross-attention + SCF (paper); 'concat' = ablation 'without fusion module'."""
    use_radar: bool = True
    """False = camera-only ablation (radar branch removed)."""
    use_camera: bool = True
    """False = radar-only network (image branch removed; the radar BEV goes to the head)."""
    lift: Literal["nominal", "calibrated"] = "nominal"
    """Image -> BEV lift: 'nominal' (RCF-Free, nominal FOV only) or 'calibrated' (projected with the extrinsic)."""
    lift_heights_m: tuple[float, ...] = (-0.3, 0.5, 1.5)
    """Heights above base_link of the cell points the calibrated lift projects, metres (water at -0.3)."""

    def validate(self) -> None:
        require(self.image_width % 8 == 0 and self.image_height % 8 == 0, "model.image_* must be multiples of 8")
        require(self.channels >= 8, "model.channels must be >= 8")
        require(self.fv_rows >= 1 and self.depth_bins >= 2, "model.fv_rows >= 1 and model.depth_bins >= 2")
        require(10.0 <= self.nominal_hfov_deg < 170.0, "model.nominal_hfov_deg must be in [10, 170)")
        require(self.fusion in ("triple", "concat"), "model.fusion must be 'triple' or 'concat'")
        require(self.lift in ("nominal", "calibrated"), "model.lift must be 'nominal' or 'calibrated'")
        require(len(self.lift_heights_m) >= 1, "model.lift_heights_m needs at least one height")
        require(self.attn_pool >= 1, "model.attn_pool must be >= 1")
        require(self.use_radar or self.use_camera, "model.use_radar and model.use_camera cannot both be false")


@dataclass
class PostConfig:
    """Decoding and rotated NMS."""

    score_threshold: float = 0.3
    """Minimum score (objectness x class probability) of a published box."""
    nms_iou: float = 0.2
    """Rotated-IoU threshold of the non-maximum suppression."""
    fuse_iou: float = 0.3
    """Rotated IoU above which boxes are score-averaged into the kept box (weighted NMS), [0, 1]; 0 = plain NMS."""
    max_boxes: int = 64
    """Maximum boxes per frame after NMS."""
    radar_refine_classes: tuple[str, ...] = ("buoy",)
    """Classes whose box centres move onto their radar returns after NMS (refine.py); empty = off."""
    radar_refine_radius_m: float = 1.5
    """Radar points within this distance of a box centre refine it, metres."""
    radar_refine_offset_m: float = 0.4
    """Distance of the refined centre beyond the returns' centroid along the line of sight, metres, >= 0."""
    radar_refine_min_rcs_dbsm: float = -2.0
    """Weakest return that refines a box (sea clutter gate; sensor-specific), dBsm; clouds without rcs pass."""
    radar_refine_miss_score_scale: float = 0.5
    """Score factor of a refined-class box without a gated return in reach, [0, 1]; 1 = off."""
    radar_position_m: tuple[float, float] = (1.0, 0.0)
    """Nominal (x, y) of the radar in base_link for the refinement, metres (the trained mounting, not a calibration)."""

    def validate(self) -> None:
        require(0.0 <= self.score_threshold <= 1.0, "post.score_threshold must be in [0, 1]")
        require(self.radar_refine_radius_m > 0, "post.radar_refine_radius_m must be > 0")
        require(math.isfinite(self.radar_refine_min_rcs_dbsm), "post.radar_refine_min_rcs_dbsm must be finite")
        require(
            0.0 <= self.radar_refine_miss_score_scale <= 1.0, "post.radar_refine_miss_score_scale must be in [0, 1]"
        )
        require(len(self.radar_position_m) == 2, "post.radar_position_m must be (x, y)")
        require(0.0 < self.nms_iou <= 1.0, "post.nms_iou must be in (0, 1]")
        require(0.0 <= self.fuse_iou <= 1.0, "post.fuse_iou must be in [0, 1]")
        require(self.max_boxes >= 1, "post.max_boxes must be >= 1")


@dataclass
class DetectorConfig:
    """Everything the network and its decoding need (stored in the checkpoint)."""

    encoder: BevPointConfig = field(default_factory=BevPointConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    post: PostConfig = field(default_factory=PostConfig)
    classes: tuple[str, ...] = CLASSES
    """Class labels; class_id indexes this list."""

    def validate(self) -> None:
        require(len(self.classes) >= 1, "classes must not be empty")
        unknown = sorted(set(self.post.radar_refine_classes) - set(self.classes))
        require(not unknown, f"post.radar_refine_classes not in classes: {unknown}")
        pool = 2 * self.model.attn_pool
        require(self.grid.cells_x % pool == 0 and self.grid.cells_y % pool == 0,
                "grid.cells_x and grid.cells_y must be multiples of 2 model.attn_pool")  # fmt: skip
        require(self.grid.x_max <= self.encoder.range_m, "grid.x_max must be <= encoder.range_m")
        require(self.grid.y_half <= self.encoder.range_m, "grid.y_half must be <= encoder.range_m")

    def with_image_size(self, width: int, height: int) -> DetectorConfig:
        """This config with another network input image size, pixels (the rest unchanged)."""
        return replace(self, model=replace(self.model, image_width=width, image_height=height))


PROFILES = Path(__file__).resolve().parent / "profiles"
"""Network profiles for other rigs (YAML of flat dotted DetectorConfig names over the defaults)."""


def load_profile(name: str) -> DetectorConfig:
    """The DetectorConfig of a profile: a name in PROFILES ('astyx') or a YAML file path.

    Raises:
        ConfigError: unknown profile, unreadable file, or a bad or unknown field.
    """
    path = Path(name) if name.endswith((".yaml", ".yml")) else PROFILES / f"{name}.yaml"
    try:
        values = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"detector profile {name!r} ({path}): {exc}") from None
    if not isinstance(values, dict):
        raise ConfigError(f"detector profile {path}: expected a mapping of dotted names")
    return from_flat(DetectorConfig, {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


@dataclass
class TrainConfig:
    """Training run (seafuse detect train)."""

    epochs: int = 30
    """Passes over the training split."""
    batch_size: int = 16
    """Frames per optimisation step."""
    lr: float = 2e-3
    """AdamW learning rate, cosine-decayed to 0.05 of it, > 0."""
    weight_decay: float = 1e-4
    """AdamW weight decay."""
    seed: int = 0
    """Seed of weights, shuffling and augmentation."""
    threads: int = 2
    """torch intra-op threads."""
    max_minutes: float = 90.0
    """Wall-clock budget, minutes: the cosine LR decay follows max(step, time) progress and training stops at the budget."""
    max_iters: int = 0
    """Stop after this many steps (0 = no limit); the smoke test uses 2."""
    val_every: int = 1
    """Validate (the curve in the .png) every this many epochs, and after the last one."""
    objectness: Literal["balanced", "quality_focal"] = "balanced"
    """Objectness loss: BCE with positives and negatives averaged apart, or the quality focal loss (GFL)."""
    mask_weight: float = 1.0
    """Weight of the FV/BEV mask supervision of the view-decoupling MLPs."""
    mount_noise_deg: float = 0.0
    """Std of a random roll/pitch/yaw of the camera mount per training image, degrees, >= 0 (0 = off)."""
    scene_rotation_deg: float = 0.0
    """Largest uniform turn of a training sample (radar, boxes, image) about base_link z, degrees, >= 0 (0 = off)."""
    point_dropout: float = 0.0
    """Largest fraction of a training sample's radar points dropped at random (uniform per sample; 0 = off)."""
    radar_dropout: float = 0.0
    """Probability that a training sample's radar is emptied (camera-only frames), [0, 1]."""
    init: str = ""
    """Checkpoint to start from (fine-tuning); empty = random initialisation."""
    ema_decay: float = 0.0
    """Per-step decay of the weight average validated and saved instead of the last step's weights; 0 = off, [0.9, 1)."""

    def validate(self) -> None:
        require(self.epochs >= 1 and self.batch_size >= 1, "train.epochs and train.batch_size must be >= 1")
        require(self.lr > 0 and self.weight_decay >= 0, "train.lr > 0 and train.weight_decay >= 0")
        require(self.threads >= 1 and self.max_minutes > 0, "train.threads >= 1 and train.max_minutes > 0")
        require(self.mount_noise_deg >= 0, "train.mount_noise_deg must be >= 0")
        require(self.val_every >= 1, "train.val_every must be >= 1")
        require(0 <= self.radar_dropout < 1, "train.radar_dropout must be in [0, 1)")
        require(0 <= self.scene_rotation_deg <= 45, "train.scene_rotation_deg must be in [0, 45]")
        require(0 <= self.point_dropout < 1, "train.point_dropout must be in [0, 1)")
        require(self.ema_decay == 0 or 0.9 <= self.ema_decay < 1, "train.ema_decay must be 0 or in [0.9, 1)")
