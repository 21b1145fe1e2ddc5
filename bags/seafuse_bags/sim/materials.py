"""Materials: visible albedo, near-infrared reflectance, LiDAR/radar behaviour per material id.

Every triangle of a scene mesh carries one material id; sensors look the id up here. The NIR
values follow the usual spectral signatures: vegetation is bright in NIR (red edge), water is
dark and specular, wet mud is darker than dry sand, so camera and LiDAR-ambient images differ the
way real ones do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Material:
    """Optical and radio properties of one surface type."""

    name: str
    albedo: tuple[float, float, float]
    """Visible RGB albedo in [0, 1]."""
    nir: float
    """Near-infrared reflectance (LiDAR ambient / reflectivity) in [0, 1]."""
    rcs_dbsm: float
    """Radar cross-section of one return from this material, dBsm."""
    radar_detect_prob: float
    """Probability that a radar ray hitting this material yields a detection."""
    lidar_dropout: float
    """Probability that a LiDAR return from this material is lost (specular water drops many)."""
    texture: float = 0.15
    """Relative amplitude of the procedural albedo/NIR texture."""


MATERIALS: tuple[Material, ...] = (
    Material("water", (0.10, 0.22, 0.30), 0.03, -25.0, 0.02, 0.85, 0.10),
    Material("mud", (0.32, 0.27, 0.22), 0.22, -20.0, 0.05, 0.05, 0.25),
    Material("sand", (0.70, 0.63, 0.48), 0.45, -20.0, 0.05, 0.02, 0.20),
    Material("vegetation", (0.20, 0.38, 0.14), 0.75, -18.0, 0.10, 0.05, 0.35),
    Material("standing_water", (0.16, 0.24, 0.28), 0.05, -25.0, 0.02, 0.70, 0.08),
    Material("concrete", (0.55, 0.55, 0.52), 0.40, 5.0, 0.60, 0.01, 0.15),
    Material("hull", (0.85, 0.85, 0.88), 0.55, 10.0, 0.90, 0.01, 0.05),
    Material("buoy", (0.90, 0.35, 0.05), 0.60, 3.0, 0.90, 0.01, 0.05),
    Material("debris", (0.45, 0.35, 0.25), 0.35, -8.0, 0.50, 0.02, 0.30),
    Material("metal", (0.35, 0.33, 0.30), 0.30, 10.0, 0.90, 0.01, 0.05),
    Material("rock", (0.40, 0.38, 0.36), 0.35, 0.0, 0.40, 0.01, 0.30),
    Material("seabed", (0.55, 0.50, 0.38), 0.30, -15.0, 0.05, 0.02, 0.35),
    Material("blade", (0.62, 0.62, 0.60), 0.50, 8.0, 0.80, 0.01, 0.02),
)
MATERIAL_IDS: dict[str, int] = {m.name: i for i, m in enumerate(MATERIALS)}


def material_id(name: str) -> int:
    """Index of a material by name (KeyError for unknown names)."""
    return MATERIAL_IDS[name]


def table(attr: str) -> np.ndarray:
    """Per-material property as an array indexed by material id ([M] or [M x 3] for albedo)."""
    return np.asarray([getattr(m, attr) for m in MATERIALS], dtype=np.float64)


WATER_IDS = np.array([MATERIAL_IDS["water"], MATERIAL_IDS["standing_water"]])
