"""How far radar localisation alone can go on the harbor scenes: an oracle, not a detector.

For every ground-truth object in the evaluated area (the detection grid inside the nominal camera
FOV) a box is placed with the object's **true** class, size and yaw at the centroid of the radar
returns that really came from it (the simulator's per-point object id), pushed `shift` metres
further along the line of sight (returns come from the near surface); an object without returns
gets no box. The fraction of objects whose box reaches IoU >= 0.5 is the recall, and so the
highest AP_BEV@0.5, of a detector that knows everything but the position and takes the position
from the radar. A camera could in principle add range to it only near the boat: at 20 m one row
of the 320 x 240 camera spans about 0.9 m of range, where a 0.6 m debris item needs ~0.15 m.

    python -m seafuse_fusion.detector.ceiling [--split test] [--scenes 16] [--out out/detector_ceiling.json]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from seafuse_bags.sim.geometry import transform_points
from seafuse_fusion.detector.config import CLASSES, DetectorConfig
from seafuse_fusion.detector.dataset import make_harbor, scene_recipe
from seafuse_fusion.detector.gen_data import RECIPE
from seafuse_fusion.detector.geometry import iou_matrix
from seafuse_fusion.detector.metrics import area_mask

SHIFTS_M = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.5)
"""Fixed line-of-sight shifts, metres; a last variant shifts by the true half depth of the box along the sight."""
SHIFT_NAMES = (*(f"{v:.1f} m" for v in SHIFTS_M), "half depth")
RANGE_BANDS_M = ((0.0, 25.0), (25.0, 45.0), (45.0, 70.0))


@dataclass
class ObjectOutcome:
    """One ground-truth object of one frame."""

    class_id: int
    range_m: float
    returns: int
    iou: list[float] = field(default_factory=list)
    """IoU of the oracle box with the object per shift of SHIFTS_M, then for the half-depth shift (0 without returns)."""


def frame_outcomes(frame, cfg: DetectorConfig, shifts: tuple[float, ...] = SHIFTS_M) -> list[ObjectOutcome]:
    """Oracle boxes of one simulator frame (camera + radar rendered with object ids)."""
    ext = frame.extrinsics["radar"]
    pts = np.stack([frame.radar_points[a] for a in ("x", "y", "z")], 1).astype(np.float64)
    xy = transform_points(ext, pts)[:, :2]
    centers = np.array([box.center for box in frame.boxes], np.float64).reshape(-1, 3)
    evaluated = area_mask(centers, cfg.grid, cfg.model.nominal_hfov_deg)  # the area BevEvaluator scores
    out = []
    for box, inside in zip(frame.boxes, evaluated):
        if box.class_id >= len(cfg.classes) or not inside:
            continue
        c = np.asarray(box.center, np.float64)
        own = xy[frame.radar_object_id == box.object_id]
        outcome = ObjectOutcome(int(box.class_id), float(np.hypot(c[0], c[1])), len(own), [0.0] * (len(shifts) + 1))
        if len(own):
            centroid = own.mean(axis=0)
            sight = (centroid - ext[:2, 3]) / (np.linalg.norm(centroid - ext[:2, 3]) + 1e-9)
            gt = np.array([[c[0], c[1], box.size[0], box.size[1], box.yaw]])
            across = box.yaw - np.arctan2(sight[1], sight[0])
            half_depth = 0.5 * (abs(box.size[0] * np.cos(across)) + abs(box.size[1] * np.sin(across)))
            for k, shift in enumerate((*shifts, half_depth)):
                est = centroid + shift * sight
                oracle = np.array([[est[0], est[1], box.size[0], box.size[1], box.yaw]])
                outcome.iou[k] = float(iou_matrix(oracle, gt)[0, 0])
        out.append(outcome)
    return out


def summarize(outcomes: list[ObjectOutcome], classes: tuple[str, ...] = CLASSES) -> dict:
    """Per class: objects, share with returns, recall@0.5 per shift, the best shift and its recall per range band."""
    table = {}
    for k, name in enumerate(classes):
        mine = [o for o in outcomes if o.class_id == k]
        if not mine:
            continue
        iou = np.array([o.iou for o in mine])
        recall = (iou >= 0.5).mean(axis=0)
        best = int(np.argmax(recall))  # ties: the smaller shift
        ranges = np.array([o.range_m for o in mine])
        bands = {}
        for lo, hi in RANGE_BANDS_M:
            band = (ranges >= lo) & (ranges < hi)
            if band.any():
                bands[f"{lo:.0f}-{hi:.0f} m"] = round(100 * float(np.mean(iou[band, best] >= 0.5)), 1)
        table[name] = {"objects": len(mine), "with_returns_pct": float(100 * np.mean([o.returns > 0 for o in mine])),
                       "recall50_pct_per_shift": [float(100 * r) for r in recall], "best_shift": SHIFT_NAMES[best],
                       "recall50_pct": float(100 * recall[best]), "recall50_pct_per_range": bands}  # fmt: skip
    table["mean_recall50_pct"] = float(np.mean([v["recall50_pct"] for v in table.values()]))
    return table


def run(split: str, scenes: int, frames_per_scene: int, cfg: DetectorConfig | None = None) -> dict:
    """Render the split's scenes (radar only, with object ids) and summarise the oracle."""
    cfg = cfg or DetectorConfig()
    outcomes: list[ObjectOutcome] = []
    for i in range(scenes):
        recipe = scene_recipe(split, i)
        frames = make_harbor(recipe).frames(
            seconds=float(frames_per_scene), rate_hz=1.0, start_s=recipe["start_s"], sensors=("radar",)
        )
        for frame in frames:
            outcomes.extend(frame_outcomes(frame, cfg))
    return {"split": split, "scenes": scenes, "frames_per_scene": frames_per_scene, "shifts": list(SHIFT_NAMES),
            "classes": summarize(outcomes, cfg.classes), "objects": [asdict(o) for o in outcomes]}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--split", choices=tuple(RECIPE), default="test")
    p.add_argument("--scenes", type=int, default=0, help="default: the split's recipe")
    p.add_argument("--out", type=Path, default=Path("out/detector_ceiling.json"))
    args = p.parse_args(argv)
    scenes, frames = RECIPE[args.split]
    report = run(args.split, args.scenes or scenes, frames)
    print(
        f"{'class':8s} {'objects':>7s} {'returns %':>9s} {'best shift':>10s} {'recall@0.5 %':>12s}  per range; per shift"
    )
    for name, row in report["classes"].items():
        if name == "mean_recall50_pct":
            continue
        print(f"{name:8s} {row['objects']:7d} {row['with_returns_pct']:9.1f} {row['best_shift']:>10s} "
              f"{row['recall50_pct']:12.1f}  {row['recall50_pct_per_range']}; "
              f"{[round(v, 1) for v in row['recall50_pct_per_shift']]}")  # fmt: skip
    print(
        f"mean over classes (the ceiling of mAP_BEV@0.5 for radar localisation): {report['classes']['mean_recall50_pct']:.1f}"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
