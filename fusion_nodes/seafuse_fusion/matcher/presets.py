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
"""The node's rotation grid, deg: every 10 deg."""
DENSE_COMPONENTS = 12
"""`dense.components` of the node default: principal axes of the width-16 search network's maps."""
DENSE_MIN_OVERLAP = 0.5
"""`dense.min_overlap` of the node default and the budget profile: below the smallest true overlap of the SRIF and
simulated pairs (0.56); a mount whose images overlap less needs a lower value."""
VERIFY_HARMONICS = 2
"""`verify.harmonics` of the node default and the budget profile: the dense score on 5 orientation harmonics."""


def fast_matching(**overrides) -> MatchingConfig:
    """The node default (docs/history/matcher.md): dense descriptor correlation over every 10 deg and 5 scales with the
    distilled width-16 search network (12 principal axes, its best 10 peaks verified), then the quadratic polish
    of the best one on the CFOG score (5 orientation harmonics) with guided matches of the primary network,
    2 torch threads; no attention refinement."""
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


BUDGET_ROTATIONS = tuple(float(a) for a in range(0, 360, 12))
"""The budget profile's rotation grid: every 12 deg."""


def budget_matching(**overrides) -> MatchingConfig:
    """The node default with every cost knob turned down (`ros_ws/config/matcher_budget.yaml`): 192 px, every
    12 deg, 6 verified peaks, the verifier at 192 px, the polish at 96 px with 24 evaluations, the primary
    network searching (the width-16 search network was distilled at 256 px) on 16 principal axes."""
    config = fast_matching(
        max_side=192,
        rotations=BUDGET_ROTATIONS,
        dense=DenseSearchConfig(hypotheses=6, min_overlap=DENSE_MIN_OVERLAP, components=16),
        verify=VerifyConfig(side=192, sigma_px=2.25, harmonics=VERIFY_HARMONICS),
        polish=PolishConfig(enabled=True, method="coordinate", side=96, max_evals=24, rounds=4, seeds=2),
    )
    return dataclasses.replace(config, **overrides)
