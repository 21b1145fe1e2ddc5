"""Wall time per stage of one match (`MatchResult.stage_ms`), so the node's /diagnostics and the benchmark can
say where a pair's time goes (the search's backbone and FFT, the dense scores, the polish) instead of only its
total. Timing only: a stage clock never changes a fit."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

STAGES = ("prepare", "backbone", "correlation", "ranking", "rotations", "refinement", "polish", "guided", "homography")
"""Stage names in pipeline order: `prepare` (grey images, resizing, the verifiers' image-0 channels), `backbone`
(the descriptor maps the dense search correlates, and image 0's local map), `correlation` (the FFT search over
rotations x scales x shifts), `ranking` (the dense scores of its best peaks), `rotations` and `refinement` (the
keypoint matchers of `search: rotations` and `refine_top`), `polish` (the polishes and the full verifier's pick),
`guided` (the guided matches behind Correspondences), `homography` (the 8-DOF refinement, homography.py)."""


class StageClock:
    """`with clock("backbone"): ...` adds the block's wall time to `ms["backbone"]` (milliseconds)."""

    def __init__(self) -> None:
        self.ms: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.ms[stage] = self.ms.get(stage, 0.0) + (time.perf_counter() - start) * 1e3


def add_stages(*parts: dict[str, float]) -> dict[str, float]:
    """Per-stage sums of several calls' `stage_ms` (a tracked polish followed by a search), in `STAGES` order."""
    total: dict[str, float] = {}
    for part in parts:
        for stage, ms in part.items():
            total[stage] = total.get(stage, 0.0) + ms
    return {stage: total[stage] for stage in sorted(total, key=_order)}


def format_stages(stage_ms: dict[str, float]) -> str:
    """'backbone 40.1, correlation 62.0, ...' (ms, `STAGES` order): one /diagnostics value."""
    return ", ".join(f"{stage} {stage_ms[stage]:.1f}" for stage in sorted(stage_ms, key=_order))


def _order(stage: str) -> int:
    return STAGES.index(stage) if stage in STAGES else len(STAGES)
