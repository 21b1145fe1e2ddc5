"""Configuration of the cross-modal matching pipeline (`CrossModalPipeline`): one dataclass per section,
a docstring per field; the matcher node's ROS parameters use the same dotted names."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from seafuse_bags.config import require

from .dense_search import DenseSearchConfig
from .polish import PolishConfig
from .verify import VerifyConfig
from .weights import ROTARY_CHECKPOINT

REFINE_CANVASES = ("rotation", "aligned")
SOURCES = ("attention", "attention_local", "descriptor")
"""Match sources: the attention matcher with semantic candidate sets (paper 000), the same matcher with
candidate sets from the local descriptors, mutual nearest neighbours of the raw local descriptors."""


@dataclass
class HomographyConfig:
    """Robust fits: homography (cv2.USAC_MAGSAC) and similarity (RANSAC)."""

    threshold_px: float = 4.0
    """MAGSAC inlier threshold of the homography, pixels of image 1 at the processing size (`max_side`)."""
    similarity_threshold_px: float = 8.0
    """RANSAC inlier threshold of the similarity, px of image 1 at max_side, > 0."""
    min_matches: int = 4
    """Fewer matches than this -> status TOO_FEW_MATCHES."""
    min_inliers: int = 4
    """Fewer inliers than this -> status TOO_FEW_MATCHES, >= 4."""
    confidence: float = 0.999
    """RANSAC confidence."""
    max_iters: int = 2000
    """Maximum MAGSAC iterations."""

    def validate(self) -> None:
        require(self.threshold_px > 0, "homography.threshold_px must be > 0")
        require(self.similarity_threshold_px > 0, "homography.similarity_threshold_px must be > 0")
        require(self.min_matches >= 4, "homography.min_matches must be >= 4")
        require(self.min_inliers >= 4, "homography.min_inliers must be >= 4")
        require(0 < self.confidence < 1, "homography.confidence must be in (0, 1)")
        require(self.max_iters >= 1, "homography.max_iters must be >= 1")


@dataclass
class MatchingConfig:
    """Cross-modal matching pipeline (network inference + robust fit)."""

    checkpoint: str = ""
    """Path of the trained checkpoint; empty = the shipped matcher/checkpoints/matcher.pt."""
    extra_checkpoints: tuple[str, ...] = (ROTARY_CHECKPOINT,)
    """Further networks whose fits join the verified pool (files in the checkpoints folder); empty = the primary only."""
    max_side: int = 256
    """Images are resized so that their longer side is this many pixels (multiple of 16)."""
    max_keypoints: int = 768
    """Keypoints kept per image (highest reliability scores)."""
    rotations: tuple[float, ...] = tuple(float(a) for a in range(0, 360, 15))
    """In-plane rotations of image 1 tried, degrees (any angle; multiples of 90 are exact pixel
    rotations, others are interpolated; canvas: `rotation_canvas`); the best verified fit wins."""
    rotation_canvas: Literal["fit", "same", "both"] = "both"
    """Canvas of a turned image 1: fit (holds all of it), same (its own size, corners cut) or both."""
    refine_top: int = 2
    """Best distinct verified fits matched again on `refine_canvases` (needs verify.enabled), 0 = off."""
    refine_canvases: tuple[str, ...] = ("rotation", "aligned")
    """Canvases of a refinement, any of: rotation (turned by the fit's angle), aligned (warped onto image 0)."""
    search: Literal["rotations", "dense", "both"] = "rotations"
    """Hypotheses: rotations (the networks on every rotation), dense (descriptor correlation search) or both."""
    dense: DenseSearchConfig = field(default_factory=DenseSearchConfig)
    rotation_candidates: int = 0
    """Rotations the attention matcher runs on (most raw-descriptor mutual neighbours first), 0 = all."""
    match_threshold: float = 0.0
    """Minimum dual-softmax probability of a mutual-nearest match."""
    semantic: Literal["trained", "none", "plain_cnn"] = "trained"
    """Candidate source: trained semantic net, none (local descriptors), or an untrained plain CNN."""
    threads: int = 1
    """torch threads and worker threads of the dense scores and polishes, >= 1."""
    seed: int = 0
    """Seed of the robust estimator (and of the plain-CNN ablation weights)."""
    sources: tuple[str, ...] = SOURCES
    """Match sources fitted per rotation, any of: attention, attention_local, descriptor."""
    models: tuple[str, ...] = ("similarity",)
    """Motion models fitted per source, any of: homography (MAGSAC), similarity (RANSAC)."""
    homography: HomographyConfig = field(default_factory=HomographyConfig)
    verify: VerifyConfig = field(default_factory=VerifyConfig)
    polish: PolishConfig = field(default_factory=PolishConfig)

    def validate(self) -> None:
        require(self.max_side >= 64 and self.max_side % 16 == 0, "max_side must be >= 64 and a multiple of 16")
        require(self.max_keypoints >= 8, "max_keypoints must be >= 8")
        require(len(self.rotations) >= 1, "rotations must not be empty")
        require(all(-360 < r < 360 for r in self.rotations), "rotations must be in (-360, 360) deg")
        require(self.rotation_candidates >= 0, "rotation_candidates must be >= 0")
        require(self.refine_top >= 0, "refine_top must be >= 0")
        require(
            set(self.refine_canvases) <= set(REFINE_CANVASES), f"refine_canvases: any of {', '.join(REFINE_CANVASES)}"
        )
        require(self.rotation_canvas in ("fit", "same", "both"), "rotation_canvas must be fit, same or both")
        require(self.search in ("rotations", "dense", "both"), "search must be rotations, dense or both")
        require(self.search == "rotations" or self.verify.enabled, "search dense/both needs verify.enabled")
        require(0 <= self.match_threshold < 1, "match_threshold must be in [0, 1)")
        require(self.semantic in ("trained", "none", "plain_cnn"), "semantic must be trained, none or plain_cnn")
        require(self.threads >= 1, "threads must be >= 1")
        require(set(self.sources) <= set(SOURCES) and self.sources, f"sources: any of {', '.join(SOURCES)}")
        require(set(self.models) <= {"homography", "similarity"} and self.models, "models: homography/similarity")
        self.homography.validate()
        self.verify.validate()
        self.dense.validate()
        self.polish.validate()
        require(not self.polish.enabled or self.verify.enabled, "polish.enabled needs verify.enabled")
