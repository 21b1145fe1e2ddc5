"""`seafuse match ...`: evaluate on a pairs folder, match one pair, train. Every command runs what the matcher
node runs (the MatchingConfig defaults) unless `--profile` names another (matcher/profiles/*.yaml or a file).

seafuse match eval PAIRS_DIR [--pairs 41-60] [--report out.json] [--profile budget]
seafuse match pair A.jpg B.jpg [--profile paper000]
seafuse match train --steps 1000 --out model.pt      (= python -m seafuse_fusion.matcher.train)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from seafuse_common.paths import cli_output_path

HELP = "cross-modal matching: evaluate, match a pair, train"


def matching_config(args: argparse.Namespace):
    """The MatchingConfig of the command line: `--profile` (default: the node's), then the given options."""
    from .matching_config import load_profile

    overrides = {"checkpoint": args.checkpoint, "max_side": args.max_side}
    if args.rotations:
        overrides["rotations"] = tuple(float(r) for r in args.rotations.split(","))
    return load_profile(args.profile, {k: v for k, v in overrides.items() if v is not None})


def _pipeline(args):
    """The pipeline of `matching_config(args)`, or None (the error printed) for a bad profile or option."""
    from seafuse_common.config import ConfigError

    from .pipeline import CrossModalPipeline

    try:
        return CrossModalPipeline(matching_config(args))
    except ConfigError as exc:
        print(f"seafuse match: {exc}", file=sys.stderr)
        return None


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--profile", default="", help="budget, paper000 or a YAML file (default: the node's)")
    p.add_argument("--checkpoint", default=None, help="checkpoint (default: the profile's, else the shipped one)")
    p.add_argument("--max-side", type=int, default=None, help="resize the longer side to this (default: the profile's)")
    p.add_argument("--rotations", default="", help="rotations of image 2 to try, deg (default: the profile's)")


def run_eval(args) -> int:
    from .evaluate import evaluate_folder, parse_indices

    folder = Path(args.pairs_dir)
    if not folder.is_dir():
        print(f"seafuse match eval: {folder} is not a directory", file=sys.stderr)
        return 2
    pipeline = _pipeline(args)
    if pipeline is None:
        return 2
    report = evaluate_folder(pipeline, folder, parse_indices(args.pairs))
    if report.num_pairs == 0:
        print(
            f"seafuse match eval: no complete pairs (pair{{i}}_1.*, pair{{i}}_2.*, gt_{{i}}.txt) in {folder}",
            file=sys.stderr,
        )
        return 2
    print(f"{folder}: {report.num_pairs} pairs  PCK@1/3/5% = {report.pck1:.1f} / {report.pck3:.1f} / {report.pck5:.1f}"
          f"  {report.ms_per_pair:.0f} ms/pair")  # fmt: skip
    if args.report:
        Path(args.report).parent.mkdir(parents=True, exist_ok=True)
        Path(args.report).write_text(json.dumps(report.to_dict(), indent=1))
    return 0


def run_pair(args) -> int:
    import cv2

    pipeline = _pipeline(args)
    if pipeline is None:
        return 2
    images = []
    for path in (args.image0, args.image1):
        img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
        if img is None:
            print(f"seafuse match pair: cannot read {path}", file=sys.stderr)
            return 2
        images.append(img[..., ::-1].copy() if img.ndim == 3 else img)
    res = pipeline.match(*images)
    fit = res.homography
    print(f"status: {fit.status.name.lower()}  matches: {fit.num_matches}  inliers: {fit.num_inliers}  "
          f"rmse: {fit.reprojection_rmse_px:.2f} px  rotation: {res.rotation_deg} deg  {res.ms:.0f} ms")  # fmt: skip
    with np.printoptions(precision=6, suppress=True):
        print(fit.H)
    return 0 if fit.status.name == "OK" else 1


def run_train(args) -> int:
    from .train import main as train_main

    return train_main(args.train_args)


def add_parser(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="match_command", metavar="ACTION")
    p = sub.add_parser("eval", help="PCK@1/3/5%% on a folder in the SRIF layout")
    p.add_argument("pairs_dir")
    p.add_argument("--pairs", default="", help="pair indices, e.g. 41-60 (default: all)")
    p.add_argument("--report", type=cli_output_path, help="write the JSON report here")
    _add_common(p)
    p.set_defaults(func=run_eval)
    p = sub.add_parser("pair", help="match two images and print the homography image 1 -> image 2")
    p.add_argument("image0")
    p.add_argument("image1")
    _add_common(p)
    p.set_defaults(func=run_pair)
    p = sub.add_parser("train", help="train the matcher (arguments of python -m seafuse_fusion.matcher.train)")
    p.add_argument("train_args", nargs=argparse.REMAINDER)
    p.set_defaults(func=run_train)
    parser.set_defaults(func=lambda _args: (parser.print_help(), 2)[1])
