"""`seafuse demo` / `make demo`: the suite's main job, end to end.

For each shipped bag (harbor, tidal_flat): start all four nodes as separate processes (the
`seafuse launch` process manager, suite ros_ws/config/suite_demo.yaml), record every output topic
to an MCAP bag, play the bag in lockstep, then evaluate the recorded outputs against the bag's
ground truth and write out/demo/report.html with its PNGs. Ends with a summary table.
"""

from __future__ import annotations

import math
import os
import shutil
import sys
import time
from pathlib import Path

from seafuse_bags.rig import configure_for_rig
from seafuse_common.paths import OUTPUT_ROOT_ENV, cli_output_path

HELP = "run the end-to-end demo and write a report"

ROOT = Path(os.environ.get("SEAFUSE_ROOT", Path(__file__).resolve().parents[3]))
NODE_NAMES = {
    "tf": "/sensor_tf",
    "icp": "/icp_aligner",
    "matcher": "/cross_modal_matcher",
    "detector": "/bev_detector",
    "recon": "/recon_trainer",
}
# The trainer learns in a worker thread at its own pace: the player does not wait for its acks.
LOCKSTEP_LABELS = ("icp", "matcher", "detector")
OUTPUT_REGEX = r"^/(recon|matcher|detector|icp)/|^/tf(_static)?$"
SUMMARY = [
    ("detector", "map_bev50", "mAP_BEV@0.5 %"),
    ("detector", "miou_bev", "mIoU_BEV %"),
    ("detector", "ap_bev50_car", "car AP_BEV@0.5 % (real)"),
    ("matcher", "pck5", "PCK@5 %"),
    ("matcher", "ok_ratio", "homography ok ratio"),
    ("matcher", "precision3", "matches within 3 px %"),
    ("matcher", "correct_per_pair", "correct matches a pair"),
    ("icp", "ate_rmse_m", "ICP ATE RMSE m"),
    ("icp", "drift_pct", "ICP drift % of path"),
    ("icp", "nerf_rmse_m", "NeRF cloud -> map RMSE m"),
    ("icp", "nerf_fitness_pct", "NeRF cloud fitness %"),
    ("icp", "nerf_correction_m", "NeRF cloud correction m"),
    ("icp", "nerf_correction_deg", "NeRF cloud correction deg"),
    ("recon", "heldout_psnr", "recon held-out PSNR dB"),
    ("recon", "mesh_chamfer_pct_extent", "mesh Chamfer % extent"),
    ("recon", "mesh_coverage_pct", "mesh coverage %"),
]


def add_parser(parser) -> None:
    parser.add_argument(
        "--out", type=cli_output_path, default=str(ROOT / "out" / "demo"), help="report directory (default out/demo)"
    )
    parser.add_argument("--scenes", default="harbor,tidal_flat", help="comma-separated shipped bags to replay")
    parser.add_argument("--suite", default=str(ROOT / "ros_ws" / "config" / "suite_demo.yaml"), help="suite file")
    parser.add_argument("--nodes", default="", help="comma-separated suite labels to run (default: all)")
    parser.add_argument("--train-s", type=float, default=75.0, help="trainer time after each bag, seconds")
    parser.add_argument("--no-real", action="store_true", help="leave out the real-radar (Astyx) detector section")
    parser.set_defaults(func=run)


def _replay(scene: str, suite, out_dir: Path, args):
    from copy import deepcopy

    from seafuse_bags.ros.replay import replay_through_suite

    suite = deepcopy(suite)
    configure_for_rig(suite, ROOT / "bags" / "data" / scene)  # survey area, LiDAR extrinsic

    output_bag = out_dir / f"{scene}_outputs"
    if output_bag.exists():
        shutil.rmtree(output_bag)
    print(f"demo: replaying bags/data/{scene} through {len(suite.nodes)} nodes in lockstep ...", flush=True)
    return replay_through_suite(
        ROOT / "bags" / "data" / scene,
        suite,
        output_bag,
        record_regex=OUTPUT_REGEX,
        lockstep=True,
        lockstep_nodes=tuple(NODE_NAMES[n.label] for n in suite.nodes if n.label in LOCKSTEP_LABELS),
        settle_s=args.train_s if any(n.label == "recon" for n in suite.nodes) else 2.0,
        log_dir=out_dir / "logs" / scene,
    )


ASTYX_FRAMES = list(range(240, 260))
"""Real radar + camera frames the demo replays (Astyx HiRes2019 validation frames, never trained on)."""


def _replay_astyx(out_dir: Path, args):
    """Import Astyx frames into a bag and replay it through suite_astyx (the detector alone), or None
    when the data set (SEAFUSE_DATA) or the Astyx checkpoint is missing."""
    from seafuse_bags.ros.astyx_import import import_astyx
    from seafuse_bags.ros.replay import replay_through_suite
    from seafuse_common.paths import real_data_dir
    from seafuse_fusion.detector.infer import ASTYX_CHECKPOINT
    from seafuse_ros.launcher import load_suite

    source = real_data_dir() / "astyx_hires2019"
    if not (source / "radar_6455").is_dir() or not ASTYX_CHECKPOINT.is_file():
        print(f"demo: no real-radar section ({source} or {ASTYX_CHECKPOINT.name} missing)", flush=True)
        return None
    input_bag, output_bag = out_dir / "astyx_input", out_dir / "astyx_outputs"
    for bag in (input_bag, output_bag):
        if bag.exists():
            shutil.rmtree(bag)
    import_astyx(source, input_bag, frames=ASTYX_FRAMES, compression=True)
    print(f"demo: replaying {len(ASTYX_FRAMES)} real Astyx frames through the detector in lockstep ...", flush=True)
    suite = load_suite(ROOT / "ros_ws" / "config" / "suite_astyx.yaml")
    configure_for_rig(suite, input_bag)  # the imported bag's sensors.yaml on /tf_static
    return replay_through_suite(input_bag, suite, output_bag,
                                record_regex=OUTPUT_REGEX, lockstep=True, lockstep_nodes=(NODE_NAMES["detector"],),
                                log_dir=out_dir / "logs" / "astyx")  # fmt: skip


def _print_summary(results: dict, replays: dict) -> None:
    scenes = list(results)
    print()
    print(f"{'metric':<26}" + "".join(f"{s:>14}" for s in scenes))
    for node, key, label in SUMMARY:
        cells = []
        for s in scenes:
            value = results[s].get(node, {"metrics": {}})["metrics"].get(key)
            cells.append("-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.3g}")
        print(f"{label:<26}" + "".join(f"{c:>14}" for c in cells))
    print(f"{'replay wall time s':<26}" + "".join(f"{replays[s].wall_s:>14.1f}" for s in scenes))
    print(
        f"{'inputs sent / acks missing':<26}"
        + "".join(f"{f'{replays[s].play.sent}/{replays[s].play.acks_missing}':>14}" for s in scenes)
    )


def run(args) -> int:
    from seafuse_fusion.suite.report import evaluate_scene, write_html
    from seafuse_ros.launcher import load_suite

    out_dir = Path(args.out).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault(OUTPUT_ROOT_ENV, str(out_dir))
    suite = load_suite(args.suite)
    if args.nodes:
        suite = suite.select(args.nodes.split(","))
    started = time.monotonic()
    results, replays = {}, {}
    for scene in [s for s in args.scenes.split(",") if s]:
        replays[scene] = _replay(scene, suite, out_dir, args)
        if replays[scene].launcher_exit != 0:
            print(replays[scene].log[-4000:], file=sys.stderr)
        results[scene] = evaluate_scene(scene, ROOT / "bags" / "data" / scene, replays[scene].output_bag, out_dir)
    if not args.no_real and (replay := _replay_astyx(out_dir, args)) is not None:
        from seafuse_fusion.detector.infer import ASTYX_CHECKPOINT, load_checkpoint
        from seafuse_fusion.suite.report import evaluate_real_detector

        replays["astyx_real"] = replay
        results["astyx_real"] = evaluate_real_detector("astyx_real", out_dir / "astyx_input", replay.output_bag, out_dir,
                                                       load_checkpoint(ASTYX_CHECKPOINT)[1])  # fmt: skip
    header = {
        "scenes": ", ".join(results),
        "wall time s": f"{time.monotonic() - started:.0f}",
        "suite": Path(args.suite).name,
    }
    report = write_html(results, out_dir, header)
    _print_summary(results, replays)
    ok = all(r.launcher_exit == 0 and r.play.acks_missing == 0 for r in replays.values())
    print(f"\ndemo: report {report} ({'all nodes ran cleanly' if ok else 'SOME NODES FAILED: see logs'})")
    return 0 if ok else 1
