"""Evaluation on a pairs folder in the SRIF layout: PCK@1/3/5 % (grid protocol) per pair and overall."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .data import PairSample, load_pair, pair_indices
from .geometry import FitStatus, pck


@dataclass
class PairReport:
    index: int
    pck1: float
    pck3: float
    pck5: float
    mean_err_px: float
    ms: float
    status: str
    num_matches: int
    num_inliers: int
    rotation_deg: float
    H: list[list[float]]


@dataclass
class EvalReport:
    """Means over pairs (PCK in percent; a failed fit scores 0 on all its grid points)."""

    pck1: float
    pck3: float
    pck5: float
    ms_per_pair: float
    num_pairs: int
    image_size: str = "max(width, height) of image 2 (the target)"
    pairs: list[PairReport] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


def evaluate_samples(matcher, samples: list[PairSample]) -> EvalReport:
    """Run `matcher.match(image0, image1)` on each sample and score it against the GT homography."""
    rows = []
    for s in samples:
        res = matcher.match(s.image0, s.image1)
        ok = res.homography.status == FitStatus.OK
        size0 = (s.image0.shape[1], s.image0.shape[0])
        size1 = (s.image1.shape[1], s.image1.shape[0])
        score = pck(res.homography.H if ok else None, s.H, size0=size0, size1=size1)
        rows.append(
            PairReport(
                s.index, score["pck1"], score["pck3"], score["pck5"], score["mean_err_px"], res.ms,
                res.homography.status.name.lower(), res.homography.num_matches, res.homography.num_inliers,
                res.rotation_deg, res.homography.H.tolist(),
            )
        )  # fmt: skip
    mean = lambda k: float(np.mean([getattr(r, k) for r in rows])) if rows else 0.0  # noqa: E731
    return EvalReport(mean("pck1"), mean("pck3"), mean("pck5"), mean("ms"), len(rows), pairs=rows)


def evaluate_folder(matcher, folder: str | Path, indices: list[int] | None = None) -> EvalReport:
    """Evaluate on pairs `indices` (default: all complete pairs) of a SRIF-layout folder."""
    available = pair_indices(folder)
    wanted = available if indices is None else [i for i in indices if i in set(available)]
    return evaluate_samples(matcher, [load_pair(folder, i) for i in wanted])


def parse_indices(text: str | None) -> list[int] | None:
    """'41-60' / '1,3,5-7' -> [41, ..., 60]; None -> None."""
    if not text:
        return None
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.strip().partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out
