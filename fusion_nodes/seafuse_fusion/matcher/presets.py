"""Named `MatchingConfig` presets, shared by the matcher node's default and `make bench-matcher`
(so the benchmark measures exactly what the node runs). Each call returns a fresh config."""

from __future__ import annotations

import dataclasses

from .dense_search import DenseSearchConfig
from .matching_config import MatchingConfig
from .polish import PolishConfig
from .verify import VerifyConfig
from .weights import SEARCH_CHECKPOINT

FAST_ROTATIONS = tuple(float(a) for a in range(0, 360, 10))
"""The node's rotation grid: every 10 deg (15 deg until 2026-12-19 21:50, docs/matcher.md "Finer grid"; 12 and
11.25 deg tried on 2026-12-21, section "Twelve principal axes")."""
DENSE_COMPONENTS = 12
"""`dense.components` of the node default since 2026-12-21 (16 before): the width-16 search network's maps need
fewer principal axes than the primary network's (docs/matcher.md, "Twelve principal axes")."""
GRID_15 = {
    "rotations": tuple(float(a) for a in range(0, 360, 15)),
    "dense": DenseSearchConfig(scales=(0.8, 1.0, 1.25), hypotheses=6),
}
"""The node's dense search until 2026-12-19 21:50 (every 15 deg, 3 scales, 6 hypotheses): `fast_matching(**GRID_15)`."""
DENSE_MIN_OVERLAP = 0.5
"""`dense.min_overlap` of the node default and the budget profile since 2026-12-21 (0.25 before; docs/matcher.md,
"Half the cells must overlap"): shifts that overlap less than half of image 0 were winning wrong peaks. Validation
PCK@5 (SRIF infrared / depth, sim) of the node 0.25 -> 0.5 -> 0.6 -> 0.7: 90.0 / 78.8 / 70.8 -> 90.0 / 79.2 / 82.5
-> 90.0 / 79.2 / 84.4 -> 90.0 / 57.1 / 70.2. 0.5 is below the smallest true overlap of every validation and test
pair (0.56, an SRIF depth pair; sim 0.65-0.67); a mount whose images overlap less needs a lower value."""

VERIFY_HARMONICS = 2
"""`verify.harmonics` of the node default and the budget profile since 2026-12-21 21:00 (0 before): the dense score
on 5 orientation Fourier components instead of the 9 channels (docs/matcher.md, "Five orientation harmonics,
bfloat16 copies")."""


def fast_matching(**overrides) -> MatchingConfig:
    """The node default (docs/matcher.md, "Dense search", "Finer grid", "A distilled search network", "Twelve
    principal axes", "A quadratic polish, one seed" and "Five orientation harmonics, bfloat16 copies"): dense
    descriptor correlation over every 10 deg and 5 scales with the distilled width-16 network (`SEARCH_CHECKPOINT`;
    12 principal axes, its best 10 peaks verified), then the quadratic polish of the best one on the CFOG score
    (polish.py, on 5 orientation harmonics) with guided matches of the primary network, 2 torch threads.
    `dense=DenseSearchConfig()` is the 2026-12-20 02:44 default (the primary network's local head searches). No
    attention refinement: the polish is more accurate than it on the validation pairs and cheaper (`refine_top=1,
    refine_canvases=("aligned",)` without polish on `GRID_15` is the default of 2026-12-19 00:30)."""
    config = MatchingConfig(
        rotations=FAST_ROTATIONS,
        search="dense",
        dense=DenseSearchConfig(network=SEARCH_CHECKPOINT, min_overlap=DENSE_MIN_OVERLAP, components=DENSE_COMPONENTS),
        extra_checkpoints=(),
        sources=("attention", "descriptor"),
        refine_top=0,
        verify=VerifyConfig(harmonics=VERIFY_HARMONICS),
        polish=PolishConfig(enabled=True, method="quadratic", rounds=2, seeds=1),
        threads=2,
    )
    return dataclasses.replace(config, **overrides)


def zero_deg_matching(**overrides) -> MatchingConfig:
    """The node default before the dense search: the canvas at 0 deg only, no refinement, 1 thread.
    Fits a rigid mount whose extrinsic guess already aligns the two images."""
    config = MatchingConfig(rotations=(0.0,), extra_checkpoints=(), sources=("attention", "descriptor"), refine_top=0)
    return dataclasses.replace(config, **overrides)


BUDGET_ROTATIONS = tuple(float(a) for a in range(0, 360, 12))
"""The budget profile's rotation grid: every 12 deg."""


def budget_matching(**overrides) -> MatchingConfig:
    """The node default with every cost knob turned down (`ros_ws/config/matcher_budget.yaml`, bench row
    "reduced"; docs/matcher.md "Faster FFT search, quarter turns tried" and "A distilled search network"):
    192 px, every 12 deg, 6 verified peaks, the verifier at 192 px, the polish at 96 px with 24 evaluations,
    the primary network searching (the width-16 search network was distilled at 256 px and lost the sim
    target at 192 px) on 16 principal axes (12 lost SRIF depth test PCK@5 70.5 -> 63.4), shifts overlapping at
    least half of image 0. It keeps the PCK@5 targets on the test split (SRIF depth / infrared 70.5 / 96.3, sim
    90.8) at about half the node default's time, with PCK@1 a third to a half lower."""
    config = fast_matching(
        max_side=192,
        rotations=BUDGET_ROTATIONS,
        dense=DenseSearchConfig(hypotheses=6, min_overlap=DENSE_MIN_OVERLAP, components=16),
        verify=VerifyConfig(side=192, sigma_px=2.25, harmonics=VERIFY_HARMONICS),
        polish=PolishConfig(enabled=True, method="coordinate", side=96, max_evals=24, rounds=4, seeds=2),
    )
    return dataclasses.replace(config, **overrides)
