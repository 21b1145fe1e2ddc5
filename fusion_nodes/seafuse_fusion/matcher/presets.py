"""Named `MatchingConfig` presets, shared by the matcher node's default and `make bench-matcher`
(so the benchmark measures exactly what the node runs). Each call returns a fresh config."""

from __future__ import annotations

import dataclasses

from .dense_search import DenseSearchConfig
from .matching_config import MatchingConfig
from .polish import PolishConfig

FAST_ROTATIONS = tuple(float(a) for a in range(0, 360, 10))
"""The node's rotation grid: every 10 deg (15 deg until 2026-12-19 21:50, docs/matcher.md "Finer grid")."""
GRID_15 = {
    "rotations": tuple(float(a) for a in range(0, 360, 15)),
    "dense": DenseSearchConfig(scales=(0.8, 1.0, 1.25), hypotheses=6),
}
"""The node's dense search until 2026-12-19 21:50 (every 15 deg, 3 scales, 6 hypotheses): `fast_matching(**GRID_15)`."""


def fast_matching(**overrides) -> MatchingConfig:
    """The node default (docs/matcher.md, "Dense search" and "Finer grid"): dense descriptor correlation
    over every 10 deg and 5 scales (its best 10 peaks verified), then the polish of the best two on the CFOG score (polish.py)
    with guided matches, primary network only, 2 torch threads. No attention refinement: the polish is
    more accurate than it on the validation pairs and cheaper (`refine_top=1, refine_canvases=("aligned",)`
    without polish on `GRID_15` is the default of 2026-12-19 00:30)."""
    config = MatchingConfig(
        rotations=FAST_ROTATIONS,
        search="dense",
        extra_checkpoints=(),
        sources=("attention", "descriptor"),
        refine_top=0,
        polish=PolishConfig(enabled=True),
        threads=2,
    )
    return dataclasses.replace(config, **overrides)


def zero_deg_matching(**overrides) -> MatchingConfig:
    """The node default before the dense search: the canvas at 0 deg only, no refinement, 1 thread.
    Fits a rigid mount whose extrinsic guess already aligns the two images."""
    config = MatchingConfig(rotations=(0.0,), extra_checkpoints=(), sources=("attention", "descriptor"), refine_top=0)
    return dataclasses.replace(config, **overrides)
