"""Configuration of the cross-modal matching pipeline (`CrossModalPipeline`): one dataclass per section,
a docstring per field, the defaults are what the matcher node runs; the node's ROS parameters use the same
dotted names. Other profiles are YAML files of dotted names over these defaults (`profiles/`, `load_profile`)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from seafuse_common.config import flatten, from_flat, require
from seafuse_common.profiles import read_profile

from .dense_search import DenseSearchConfig
from .homography import FullHomographyConfig
from .polish import PolishConfig
from .verify import VerifyConfig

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
    extra_checkpoints: tuple[str, ...] = ()
    """Further networks whose fits join the verified pool (files in the checkpoints folder); empty = the primary only."""
    max_side: int = 256
    """Longer side of the processed images, px, >= 64 and a multiple of 16."""
    max_keypoints: int = 768
    """Keypoints kept per image (highest reliability scores), >= 8."""
    rotations: tuple[float, ...] = tuple(float(a) for a in range(0, 360, 10))
    """In-plane rotations of image 1 tried, deg, each in (-360, 360); the best verified fit wins."""
    rotation_canvas: Literal["fit", "same", "both"] = "both"
    """Canvas of a turned image 1: fit (holds all of it), same (its own size, corners cut) or both."""
    refine_top: int = 0
    """Best distinct verified fits matched again on `refine_canvases` (needs verify.enabled), 0 = off."""
    refine_canvases: tuple[str, ...] = ("rotation", "aligned")
    """Canvases of a refinement, any of: rotation (turned by the fit's angle), aligned (warped onto image 0)."""
    search: Literal["rotations", "dense", "both"] = "dense"
    """Hypotheses: rotations (the networks on every rotation), dense (descriptor correlation search) or both."""
    dense: DenseSearchConfig = field(default_factory=DenseSearchConfig)
    rotation_candidates: int = 0
    """Rotations the attention matcher runs on (most raw-descriptor mutual neighbours first), 0 = all."""
    match_threshold: float = 0.0
    """Minimum dual-softmax probability of a mutual-nearest match, [0, 1)."""
    semantic: Literal["trained", "none", "plain_cnn"] = "trained"
    """Candidate source: trained semantic net, none (local descriptors), or an untrained plain CNN."""
    threads: int = 2
    """torch threads and worker threads of the dense scores and polishes, >= 1."""
    seed: int = 0
    """Seed of the robust estimator (and of the plain-CNN ablation weights)."""
    sources: tuple[str, ...] = ("attention", "descriptor")
    """Match sources fitted per rotation, any of: attention, attention_local, descriptor."""
    models: tuple[str, ...] = ("similarity",)
    """Motion models fitted per source, any of: homography (MAGSAC), similarity (RANSAC)."""
    homography: HomographyConfig = field(default_factory=HomographyConfig)
    verify: VerifyConfig = field(default_factory=VerifyConfig)
    polish: PolishConfig = field(default_factory=PolishConfig)
    full_homography: FullHomographyConfig = field(default_factory=FullHomographyConfig)

    @property
    def runs_attention(self) -> bool:
        """Whether a match runs the full networks (semantic net, attention matcher): a rotation search or a
        refinement; the dense search and the polish's guided matches run the local head only."""
        return self.search != "dense" or self.refine_top > 0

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
        self.full_homography.validate()
        require(not self.polish.enabled or self.verify.enabled, "polish.enabled needs verify.enabled")


PROFILES = Path(__file__).resolve().parent / "profiles"
"""Matching profiles besides the node default: YAML files of flat dotted MatchingConfig names over the defaults."""


def profile_values(name: str) -> dict[str, Any]:
    """{dotted name: value} of a profile: a name in PROFILES ('budget'), a YAML file path, or '' (the defaults: {}).

    Raises:
        ConfigError: unknown profile, unreadable file, or not a flat mapping.
    """
    return read_profile(name, PROFILES, "matching profile")


def load_profile(name: str, overrides: dict[str, Any] | None = None, **fields: Any) -> MatchingConfig:
    """The MatchingConfig of a profile (`profile_values`; '' = the node default), then `overrides`
    ({dotted name: value}) and `fields` (dataclasses.replace of top-level fields); validated.

    Raises:
        ConfigError: unknown profile, or a bad or unknown field.
    """
    values = {**profile_values(name), **(overrides or {})}
    config = from_flat(MatchingConfig, {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})
    if fields:
        config = replace(config, **fields)
        config.validate()
    return config


def changed_fields(config: MatchingConfig) -> dict[str, Any]:
    """{dotted name: value} of the fields where `config` differs from the node default."""
    default = flatten(MatchingConfig())
    return {name: value for name, value in flatten(config).items() if value != default[name]}
