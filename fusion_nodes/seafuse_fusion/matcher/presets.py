"""Named `MatchingConfig` presets, shared by the matcher node's default and `make bench-matcher`
(so the benchmark measures exactly what the node runs). Each call returns a fresh config."""

from __future__ import annotations

import dataclasses

from .pipeline import MatchingConfig


def fast_matching(**overrides) -> MatchingConfig:
    """The node default (docs/matcher.md, "Dense search"): dense descriptor correlation over every
    15 deg and 3 scales, then one attention refinement on the aligned canvas, primary network only,
    2 torch threads. Test split PCK@5 62.5 / 91.3 / 70.0 (SRIF depth / infrared, sim); 124-175 ms per
    512 px pair on one 2-core box, 290-445 ms on another (docs/matcher.md, "Dense search")."""
    config = MatchingConfig(
        search="dense",
        extra_checkpoints=(),
        sources=("attention", "descriptor"),
        refine_top=1,
        refine_canvases=("aligned",),
        threads=2,
    )
    return dataclasses.replace(config, **overrides)


def zero_deg_matching(**overrides) -> MatchingConfig:
    """The node default before the dense search: the canvas at 0 deg only, no refinement, 1 thread.
    Fits a rigid mount whose extrinsic guess already aligns the two images."""
    config = MatchingConfig(rotations=(0.0,), extra_checkpoints=(), sources=("attention", "descriptor"), refine_top=0)
    return dataclasses.replace(config, **overrides)
