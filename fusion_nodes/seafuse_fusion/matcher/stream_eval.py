"""Evaluation on streams of pairs (`sim_pairs.tidal_flat_streams`): every pair searched independently against
`FitTracker` configurations, interleaved pair by pair (so a drift of the machine's speed reaches each alike),
with the pairs resized to a longer side of `side` px (issue 5 times 512 px pairs)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .bag_eval import latency
from .data import PairSample
from .geometry import FitStatus, pck
from .pipeline import CrossModalPipeline
from .tracking import FitTracker, TrackingConfig


@dataclass
class StreamReport:
    """One method over all pairs of all streams (PCK in percent; a failed fit scores 0)."""

    method: str
    pck1: float
    pck3: float
    pck5: float
    ms_mean: float
    """Mean wall time per pair, milliseconds (what a stream costs)."""
    ms_median: float
    ms_p90: float
    ms_max: float
    """The slowest pair (a searched one, when tracking)."""
    searched: float
    """Fraction of the pairs that ran a full search."""
    ms_p90_tracked: float
    """p90 wall time of the pairs that did not search (a tracked polish), ms; nan when none."""
    ms_p90_searched: float
    """p90 wall time of the pairs that ran a full search, ms; nan when none."""
    pairs: int
    streams: int


def resized(sample: PairSample, side: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(image 0, image 1, GT H) with both images resized to a longer side of `side` px (bilinear)."""
    s0, s1 = side / max(sample.image0.shape[:2]), side / max(sample.image1.shape[:2])
    image0 = cv2.resize(sample.image0, None, fx=s0, fy=s0, interpolation=cv2.INTER_LINEAR)
    image1 = cv2.resize(sample.image1, None, fx=s1, fy=s1, interpolation=cv2.INTER_LINEAR)
    return image0, image1, np.diag([s1, s1, 1.0]) @ sample.H @ np.diag([1 / s0, 1 / s0, 1.0])


def evaluate_streams(
    pipeline: CrossModalPipeline,
    streams: list[list[PairSample]],
    trackings: dict[str, TrackingConfig | None],
    *,
    side: int = 512,
) -> list[StreamReport]:
    """One report per method: None = every pair searched (`pipeline.match`), else a fresh FitTracker per
    stream with that configuration. The methods take turns on each pair."""
    rows: dict[str, list[tuple[float, float, float, float, bool]]] = {name: [] for name in trackings}
    for stream in streams:
        trackers = {name: FitTracker(pipeline, cfg) if cfg else None for name, cfg in trackings.items()}
        for sample in stream:
            image0, image1, H = resized(sample, side)
            sizes = {"size0": image0.shape[1::-1], "size1": image1.shape[1::-1]}
            for name, tracker in trackers.items():
                if tracker is None:
                    result = pipeline.match(image0, image1)
                    fit, ms, searched = result.homography, result.ms, True
                else:
                    match = tracker.match(image0, image1)
                    fit, ms, searched = match.result.homography, match.ms, match.searched
                score = pck(fit.H, H, **sizes) if fit.status == FitStatus.OK else {"pck1": 0, "pck3": 0, "pck5": 0}
                rows[name].append((score["pck1"], score["pck3"], score["pck5"], ms, searched))
    reports = []
    for name, values in rows.items():
        table = np.asarray(values, np.float64)
        ms, searched = table[:, 3], table[:, 4] > 0
        reports.append(StreamReport(
            name, *(float(v) for v in table[:, :3].mean(0)), float(ms.mean()), float(np.median(ms)),
            float(np.percentile(ms, 90)), float(ms.max()), float(searched.mean()), latency(ms[~searched])["ms_p90"],
            latency(ms[searched])["ms_p90"], len(values), len(streams),
        ))  # fmt: skip
    return reports
