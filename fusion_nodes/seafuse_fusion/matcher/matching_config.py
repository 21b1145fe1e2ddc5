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
    """RANSAC inlier threshold of the similarity, pixels of image 1 at the processing size: one
    keypoint cell (the cell-centre keypoints are off by up to half a cell in each image)."""
    min_matches: int = 4
    """Fewer matches than this -> status TOO_FEW_MATCHES."""
    min_inliers: int = 4
    """Fewer inliers than this -> status TOO_FEW_MATCHES (the dense verification, not the inlier
    count, decides between fits: right fits with 4-9 inliers exist on real pairs)."""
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
    """Further networks whose hypotheses join the verified pool (a bare file name is looked up in the
    shipped checkpoints folder); empty = the primary network only. The shipped one uses rotary
    positions (no "same place" prior) and is right on other pairs than the primary one."""
    max_side: int = 256
    """Images are resized so that their longer side is this many pixels (multiple of 16)."""
    max_keypoints: int = 768
    """Keypoints kept per image (highest reliability scores)."""
    rotations: tuple[float, ...] = tuple(float(a) for a in range(0, 360, 15))
    """In-plane rotations of image 1 tried, degrees (any angle; multiples of 90 are exact pixel
    rotations, others are interpolated; canvas: `rotation_canvas`); the best verified fit wins."""
    rotation_canvas: Literal["fit", "same", "both"] = "both"
    """Canvas of a rotated image 1: 'fit' = the smallest that holds all of it (another aspect ratio
    for non-square images at 90 deg), 'same' = its own size about its centre (corners cut), 'both' =
    one hypothesis per canvas (up to twice the time; validation PCK@5 fit -> both: SRIF depth 1-20
    49.8 -> 66.8, infrared 1-20 67.3 -> 82.8, sim seeds 200 76.2 -> 78.1; 'same' alone: 67.3 /
    78.9 / 46.0). Rotations where both canvases are the same exact pixel rotation run once."""
    refine_top: int = 2
    """Coarse-to-fine: the best this many distinct verified fits (image-0 corners > 8 px apart) are
    refined: image 1 is turned by each one's own angle (both canvases) and warped onto image 0 by it
    (`refine_canvases`), matched again by every network, and the new fits join the verified pool
    (needs verify.enabled; 0 = off). Validation PCK@5 (SRIF 1-20, sim seeds 200), 0 -> 2: depth
    66.8 -> 74.4, infrared 82.8 -> 98.5, sim 78.1 -> 82.0; 3 more canvases per refined fit (24 rotations
    on both canvases: 46 -> 52)."""
    refine_canvases: tuple[str, ...] = ("rotation", "aligned")
    """Canvases of a refinement: rotation (image 1 turned by the fit's angle on both canvas kinds)
    and/or aligned (image 1 warped onto image 0 by the fit: rotation, scale and shift undone)."""
    search: Literal["rotations", "dense", "both"] = "rotations"
    """Hypotheses before the refinement: rotations = the networks' matches on every canvas of `rotations`
    (`sources` x `models`); dense = dense descriptor correlation over `rotations` x `dense.scales` x all
    shifts (dense_search.py; primary network, one batched backbone pass, no matching: a fast search whose
    peaks the refinement then matches with `sources`); both = the union."""
    dense: DenseSearchConfig = field(default_factory=DenseSearchConfig)
    rotation_candidates: int = 0
    """The attention matcher and fit run only on this many rotations, those with the most mutual
    nearest neighbours of the raw local descriptors (cheap pre-selection); 0 = all rotations."""
    match_threshold: float = 0.0
    """Minimum dual-softmax probability of a mutual-nearest match."""
    semantic: Literal["trained", "none", "plain_cnn"] = "trained"
    """Candidate source: trained semantic net, none (local descriptors), or an untrained plain CNN."""
    threads: int = 1
    """torch intra-op threads, and as many worker threads for the dense scores and polishes (> 1: they run
    side by side, same results); 1 is much faster than 2 when other jobs share the cores (OpenMP barriers)."""
    seed: int = 0
    """Seed of the robust estimator (and of the plain-CNN ablation weights)."""
    sources: tuple[str, ...] = SOURCES
    """Match sources fitted per rotation, any of: attention (the attention matcher with semantic
    candidate sets, paper 000), attention_local (the same matcher, candidate sets from the local
    descriptors), descriptor (mutual nearest neighbours of the raw local descriptors: no positional
    input, so no position prior)."""
    models: tuple[str, ...] = ("similarity",)
    """Motion models fitted per source: homography (MAGSAC, 4-point) and/or similarity (RANSAC,
    2-point: far more likely to draw the right model at low inlier ratios)."""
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
