"""`make bench-matcher`: PCK@1/3/5 % on SRIF Optical-Depth / Optical-Infrared pairs 41-60 and on
simulated tidal_flat pairs (viewpoint gaps 0-30 deg, illumination changes; and with the camera tilted
10-25 deg off nadir), SIFT+MAGSAC and ORB+MAGSAC measured in the same run, ms per pair at 256/512/1024 px, the semantic-backbone
ablation (paper 000 Table 4), and simulated streams of pairs searched pair by pair against tracking
(tracking.py, the node default). Ratios are against SIFT+MAGSAC of the same run (the stream rows: against
searching every pair). On the shipped simulated bags (tidal_flat, harbor) the node's configuration (panorama crop,
every pair searched and tracked) is scored per correspondence against ground truth (bag_eval.py): precision at
1 / 3 / 5 px of the ambient image and correct (<= 3 px) correspondences per pair. Latency per pair: median, p90, max.

    python -m seafuse_fusion.matcher.bench [--out out/bench_matcher.json] [--quick] [--parts bags --bag-pairs 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

import cv2
import numpy as np

from .bag_eval import evaluate_bag, latency, load_bag_pairs
from .baselines import ClassicalMatcher
from .data import load_pair, pair_indices
from .evaluate import evaluate_samples
from .matching_config import MatchingConfig, load_profile
from .panorama import PanoramaConfig, guess_from_sensors
from .pipeline import CrossModalPipeline
from .precision import precision_name, resolve_precision
from .sim_pairs import tidal_flat_pairs, tidal_flat_streams
from .stages import add_stages, format_stages
from .stream_eval import evaluate_streams
from .tracking import TrackingConfig
from .train import SRIF_ROOT
from .weights import load_net

OUT_DEFAULT = Path(__file__).resolve().parents[3] / "out" / "bench_matcher.json"
BAGS = Path(__file__).resolve().parents[3] / "bags" / "data"


NODE_MATCHING = MatchingConfig()
"""What the matcher node runs: the MatchingConfig defaults."""
BUDGET_MATCHING = load_profile("budget")
"""The budget profile (matcher/profiles/budget.yaml)."""
NO_HOMOGRAPHY_MATCHING = dataclasses.replace(
    NODE_MATCHING, full_homography=dataclasses.replace(NODE_MATCHING.full_homography, enabled=False)
)
"""Ablation: the node default without the 8-DOF stage after the polish (homography.py)."""
TILTED = "sim tidal_flat, camera 10-25 deg off nadir"
"""The tilted-camera sim set: a true projective camera -> ambient homography."""
PAPER_PROFILE = "paper000"
"""Paper 000's verified attention matcher (matcher/profiles/paper000.yaml), the base of the paper rows."""


def base_config(args: argparse.Namespace) -> MatchingConfig:
    """The paper rows' base: `PAPER_PROFILE` with the bench's `--checkpoint`."""
    return load_profile(PAPER_PROFILE, checkpoint=args.checkpoint or "")


def paper_pipeline(base: MatchingConfig, rotations: tuple[float, ...]) -> MatchingConfig:
    """The unverified paper-000 pipeline: attention matches, MAGSAC homography, most inliers wins."""
    homography = dataclasses.replace(base.homography, min_matches=12, min_inliers=10)
    verify = dataclasses.replace(base.verify, enabled=False)
    return dataclasses.replace(base, rotations=rotations, sources=("attention",), models=("homography",),
                               homography=homography, verify=verify, extra_checkpoints=())  # fmt: skip


def _methods(net, base: MatchingConfig) -> dict:
    """The node default, the shipped profile, paper 000's attention matcher (verified over 24 rotations, and its
    own unverified pipeline), its semantic-backbone ablations, and the classical baselines."""
    return {
        "node default (dense search)": CrossModalPipeline(NODE_MATCHING, net=net),
        "budget profile": CrossModalPipeline(BUDGET_MATCHING, net=net),
        "ablation: no 8-DOF stage": CrossModalPipeline(NO_HOMOGRAPHY_MATCHING, net=net),
        "paper 000 matcher, 24 rot., verified": CrossModalPipeline(base, net=net),
        "unverified paper pipe, 4 rot": CrossModalPipeline(paper_pipeline(base, (0.0, 90.0, 180.0, 270.0)), net=net),
        "unverified paper pipe, 0 deg": CrossModalPipeline(paper_pipeline(base, (0.0,)), net=net),
        "ablation: no semantic": CrossModalPipeline(dataclasses.replace(base, semantic="none"), net=net),
        "ablation: plain CNN": CrossModalPipeline(dataclasses.replace(base, semantic="plain_cnn"), net=net),
        "SIFT+MAGSAC": ClassicalMatcher("sift"),
        "ORB+MAGSAC": ClassicalMatcher("orb"),
    }


def _is_wanted(name: str, wanted: list[str]) -> bool:
    """`--methods`: the method runs when its name holds one of the wanted substrings (all run when none)."""
    return not wanted or any(w in name for w in wanted)


def _timing(net, base: MatchingConfig, sample, repeats: int, wanted: list[str]) -> list[dict]:
    """Median ms per variant at 256 / 512 / 1024 px (round-robin); wanted: method-name substrings (all when
    empty; SIFT+MAGSAC always runs, the ratios are taken against it)."""
    rows = []
    variants = [
        ("node default, 2 threads", NODE_MATCHING),
        ("node default, 1 thread", dataclasses.replace(NODE_MATCHING, threads=1)),
        ("ablation: no 8-DOF stage, 2 threads", NO_HOMOGRAPHY_MATCHING),
        ("budget profile, 2 threads", BUDGET_MATCHING),
        ("paper 000 matcher, 24 rot., 1 thread", base),
        ("unverified paper pipe, 0 deg", paper_pipeline(base, (0.0,))),
    ]
    variants = [(name, cfg) for name, cfg in variants if _is_wanted(name, wanted)]
    for side in (256, 512, 1024):
        im0 = cv2.resize(sample.image0, (side, side), interpolation=cv2.INTER_LINEAR)
        im1 = cv2.resize(sample.image1, (side, side), interpolation=cv2.INTER_LINEAR)
        matchers = {name: CrossModalPipeline(cfg, net=net) for name, cfg in variants}
        matchers["SIFT+MAGSAC"] = ClassicalMatcher("sift")
        rows += _interleaved_medians(matchers, im0, im1, repeats, side=side)
    return rows


def _interleaved_medians(matchers: dict, im0: np.ndarray, im1: np.ndarray, repeats: int, *, side: int) -> list[dict]:
    """Median ms per matcher, the repeats taken round-robin (one call of each matcher per round), so a drift
    in the shared machine's speed reaches every method alike and the same-run ratios hold; a matcher whose
    warm-up call took over a second runs in the first 3 rounds only."""
    warm = {name: matcher.match(im0, im1).ms for name, matcher in matchers.items()}
    ms: dict[str, list[float]] = {name: [] for name in matchers}
    stages: dict[str, list[dict]] = {name: [] for name in matchers}
    for round_index in range(repeats):
        for name, matcher in matchers.items():
            if warm[name] < 1000 or round_index < 3:
                result = matcher.match(im0, im1)
                ms[name].append(result.ms)
                stages[name].append(result.stage_ms)
    rows = []
    for name, matcher in matchers.items():
        processed = matcher.config.max_side if isinstance(matcher, CrossModalPipeline) else side  # SIFT: the input
        names = {stage for call in stages[name] for stage in call}
        stage_ms = {stage: float(np.median([call.get(stage, 0.0) for call in stages[name]])) for stage in names}
        rows.append({"px": side, "method": name, "processed_side": processed, **latency(ms[name]),
                     "calls": len(ms[name]), "stage_ms_median": add_stages(stage_ms)})  # fmt: skip
    return rows


def run(args) -> dict:
    net = load_net(args.checkpoint) if args.checkpoint else load_net()
    base = base_config(args)
    methods = _methods(net, base)
    wanted = [w.strip() for w in args.methods.split(",")] if args.methods else []
    if wanted:  # a subset (by name substring); SIFT stays: the ratios are taken against it
        methods = {k: v for k, v in methods.items() if k == "SIFT+MAGSAC" or _is_wanted(k, wanted)}
    datasets = {}
    parts = set(args.parts.split(","))
    # SRIF: the networks train on pairs 1-30, settings are chosen on 31-40 (part "val"), 41-60 is the test split.
    splits = {"41-60": range(41, 61) if not args.quick else range(41, 46)}
    if "val" in parts:
        splits["31-40 (validation)"] = range(31, 41) if not args.quick else range(31, 36)
    for folder, part in (("Optical-Depth", "depth"), ("Optical-Infrared", "infrared")):
        if part not in parts:
            continue
        available = set(pair_indices(SRIF_ROOT / folder))
        for split, wanted_pairs in splits.items():
            datasets[f"SRIF {folder} {split}"] = [
                load_pair(SRIF_ROOT / folder, i) for i in wanted_pairs if i in available
            ]
    if "sim" in parts:
        datasets["sim tidal_flat (gaps 0-30 deg)"] = tidal_flat_pairs(16 if not args.quick else 4, seed=100)
    if "tilt" in parts:  # seeds 400+: neither trained on (1000+) nor used to choose a setting (200, 300)
        datasets[TILTED] = tidal_flat_pairs(16 if not args.quick else 4, seed=400, camera_tilt_deg=(10.0, 25.0))
    results = []
    for dname, samples in datasets.items():
        for mname, matcher in methods.items():
            rep = evaluate_samples(matcher, samples)
            results.append({"dataset": dname, "method": mname, "pck1": rep.pck1, "pck3": rep.pck3, "pck5": rep.pck5,
                            "ms_per_pair": rep.ms_per_pair, **latency([p.ms for p in rep.pairs]), "pairs": rep.num_pairs,
                            "ok_fits": sum(p.status == "ok" for p in rep.pairs)})  # fmt: skip
            print(f"  {dname:32s} {mname:30s} PCK5 {rep.pck5:5.1f}", flush=True)
    for r in results:
        base_row = next(b for b in results if b["dataset"] == r["dataset"] and b["method"] == "SIFT+MAGSAC")
        r["pck5_vs_sift"] = r["pck5"] / base_row["pck5"] if base_row["pck5"] > 0 else None
    timing = _timing(net, base, load_pair(SRIF_ROOT / "Optical-Depth", 41), 7, wanted) if "timing" in parts else []
    streams = _streams(net, quick=args.quick) if "stream" in parts else []
    bags = _bag_rows(net, limit=args.bag_pairs or (3 if args.quick else None)) if "bags" in parts else []
    return {"config": dataclasses.asdict(NODE_MATCHING), "paper_config": dataclasses.asdict(base),
            "checkpoint": args.checkpoint or "shipped", "torch_threads": NODE_MATCHING.threads, "load_average": os.getloadavg(),
            "dense_precision_auto": precision_name(resolve_precision("auto")),
            "image_size_for_pck": "max(width, height) of image 2", "results": results, "timing": timing,
            "streams": streams, "bags": bags, "unix_time": time.time()}  # fmt: skip


STREAM_METHODS = {
    "node, every pair searched (tracking off)": None,
    "node, tracking, search every 5 (node default)": TrackingConfig(),
    "node, tracking, search every 3": TrackingConfig(full_every=3),
    "node, tracking, search only on failure": TrackingConfig(full_every=0),
}


def _streams(net, *, quick: bool) -> list[dict]:
    """The node default on 16 simulated streams of 10 pairs (the sim set's scenes, mounts and lighting; 4 x 4
    with --quick) at 512 px, each pair searched against tracking; ratios against searching every pair."""
    count, frames = (4, 4) if quick else (16, 10)
    reports = evaluate_streams(CrossModalPipeline(NODE_MATCHING, net=net), tidal_flat_streams(count, frames, seed=100),
                               STREAM_METHODS)  # fmt: skip
    rows = [dataclasses.asdict(r) for r in reports]
    for row in rows:
        row["ms_mean_vs_search"] = row["ms_mean"] / rows[0]["ms_mean"]
        print(f"  stream {row['method']:44s} PCK5 {row['pck5']:5.1f} {row['ms_mean']:6.0f} ms", flush=True)
    return rows


BAG_METHODS = {
    "node, every pair searched (tracking off)": TrackingConfig(enabled=False),
    "node, tracking (node default)": TrackingConfig(),
}


def _bag_rows(net, *, limit: int | None) -> list[dict]:
    """The node's configuration as a bag replay runs it (`MatchingConfig()`, the panorama guess from the bag's
    sensors.yaml) on the shipped tidal_flat and harbor bags, the first `limit` pairs of each (all when None) in stamp
    order, scored per correspondence (bag_eval.py)."""
    rows = []
    for scene in ("tidal_flat", "harbor"):
        rig, pairs = load_bag_pairs(BAGS / scene, limit=limit)
        panorama = guess_from_sensors(PanoramaConfig(), BAGS / scene / "sensors.yaml")
        for method, tracking in BAG_METHODS.items():
            row = {"bag": scene, "method": method, "ambient": "panorama" if rig.ambient.panoramic else "pinhole"}
            row.update(evaluate_bag(rig, pairs, matching=NODE_MATCHING, tracking=tracking, panorama=panorama,
                                    net=net))  # fmt: skip
            rows.append(row)
            print(f"  bag {scene:10s} {method:42s} P@3px {row['precision3']:5.1f} correct/pair {row['correct_per_pair']:6.1f}",
                  flush=True)  # fmt: skip
    return rows


def print_table(report: dict) -> None:
    print(f"\ndense.precision auto runs the local heads in {report.get('dense_precision_auto', 'float32')} here")
    print(f"\n{'dataset':34s} {'method':30s} {'PCK@1':>6s} {'PCK@3':>6s} {'PCK@5':>6s} {'x SIFT':>7s} {'ok':>6s} "
          f"{'ms/pair':>8s} {'median':>7s} {'p90':>6s} {'max':>6s}")  # fmt: skip
    for r in report["results"]:
        ratio = f"{r['pck5_vs_sift']:.1f}" if r["pck5_vs_sift"] is not None else "n/a"
        print(f"{r['dataset']:34s} {r['method']:30s} {r['pck1']:6.1f} {r['pck3']:6.1f} {r['pck5']:6.1f} {ratio:>7s} "
              f"{r['ok_fits']:>3d}/{r['pairs']:<2d} {r['ms_per_pair']:8.0f} {r['ms_median']:7.0f} {r['ms_p90']:6.0f} "
              f"{r['ms_max']:6.0f}")  # fmt: skip
    print(f"\n{'input px':>8s} {'method':36s} {'processed side':>14s} {'ms (median)':>12s} {'p90':>7s} {'max':>7s}")
    for t in report["timing"]:
        print(f"{t['px']:8d} {t['method']:36s} {t['processed_side']:14d} {t['ms_median']:12.1f} {t['ms_p90']:7.1f} "
              f"{t['ms_max']:7.1f}")  # fmt: skip
    print("\nwhere the time goes, median ms per stage (stages.STAGES)")
    for t in report["timing"]:
        if t.get("stage_ms_median") and "node" in t["method"] and t["px"] == 512:
            print(f"{t['px']:8d} {t['method']:36s} {format_stages(t['stage_ms_median'])}")
    print(f"\n{'stream method (512 px)':46s} {'PCK@1':>6s} {'PCK@3':>6s} {'PCK@5':>6s} {'ms mean':>8s} {'x search':>8s} "
          f"{'median':>7s} {'p90':>6s} {'max':>6s} {'searched':>8s} {'p90 tracked':>11s} {'p90 searched':>12s}")  # fmt: skip
    for r in report["streams"]:
        print(f"{r['method']:46s} {r['pck1']:6.1f} {r['pck3']:6.1f} {r['pck5']:6.1f} {r['ms_mean']:8.0f} "
              f"{r['ms_mean_vs_search']:8.2f} {r['ms_median']:7.0f} {r['ms_p90']:6.0f} {r['ms_max']:6.0f} "
              f"{r['searched']:8.2f} {r['ms_p90_tracked']:11.0f} {r['ms_p90_searched']:12.0f}")  # fmt: skip
    _print_bags(report.get("bags", []))


def _print_bags(rows: list[dict]) -> None:
    """The per-correspondence rows: precision % at 1 / 3 / 5 px of the ambient image (all published; inliers)."""
    if not rows:
        return
    print(f"\n{'bag (node config, per correspondence)':40s} {'method':42s} {'P@1px':>6s} {'P@3px':>6s} {'P@5px':>6s} "
          f"{'inl P@3':>7s} {'PCK@5':>6s} {'correct/pair':>12s} {'scorable':>9s} {'pairs':>5s} {'median':>7s} {'p90':>6s} {'max':>6s}")  # fmt: skip
    for r in rows:
        print(f"{r['bag'] + ' (' + r['ambient'] + ')':40s} {r['method']:42s} {r['precision1']:6.1f} {r['precision3']:6.1f} "
              f"{r['precision5']:6.1f} {r['inlier_precision3']:7.1f} {_cell(r.get('pck5'))} {r['correct_per_pair']:12.1f} "
              f"{r['scorable']:>4d}/{r['matches']:<4d} {r['pairs']:5d} {r['ms_median']:7.0f} {r['ms_p90']:6.0f} "
              f"{r['ms_max']:6.0f}")  # fmt: skip


def _cell(value: float | None) -> str:
    return f"{value:6.1f}" if value is not None else f"{'-':>6s}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=OUT_DEFAULT)
    p.add_argument("--checkpoint", default="")
    p.add_argument("--quick", action="store_true", help="5 SRIF pairs per folder, 4 sim pairs")
    p.add_argument(
        "--parts",
        default="depth,infrared,val,sim,tilt,timing,stream,bags",
        help="comma list of depth,infrared,val (their validation pairs 31-40 too),sim,tilt,timing,stream,bags",
    )
    p.add_argument(
        "--bag-pairs", type=int, default=0, help="bags: the first N pairs of each bag (default: all; 3 with --quick)"
    )
    p.add_argument(
        "--methods", default="", help="comma list of method-name substrings to run, timing too (default: all)"
    )
    args = p.parse_args(argv)
    report = run(args)
    print_table(report)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
