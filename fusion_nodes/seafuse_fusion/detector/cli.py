"""`seafuse detect`: train the RCF-Free detector, evaluate it on a bag with /gt/boxes."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from seafuse_bags.paths import cli_output_path


def image_size(text: str) -> tuple[int, int]:
    """'320x240' -> (320, 240); argparse type of --image-size."""
    width, sep, height = text.lower().partition("x")
    if not sep or not width.isdigit() or not height.isdigit() or int(width) < 8 or int(height) < 8:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, e.g. 320x240, got {text!r}")
    return int(width), int(height)


def add_parser(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="detect_command", metavar="ACTION")
    ev = sub.add_parser("eval", help="mAP_BEV@0.5 / mIoU_BEV / ms_per_frame on a bag with /gt/boxes")
    ev.add_argument("bag", help="rosbag2 directory with /camera/image_raw, /radar/points, /gt/boxes")
    ev.add_argument("--checkpoint", default="", help="default: the shipped checkpoint")
    ev.add_argument("--report", type=cli_output_path, help="write the JSON report here")
    ev.add_argument("--empty-radar", action="store_true", help="ignore the radar (camera-only run)")
    ev.add_argument("--threads", type=int, default=2)
    ev.set_defaults(func=run_eval)
    tr = sub.add_parser("train", help="generate/reuse the harbor dataset and train a checkpoint")
    tr.add_argument(
        "--out",
        type=cli_output_path,
        required=True,
        help="checkpoint path (.pt); curves .png and .history.json beside it",
    )
    tr.add_argument(
        "--data-root", default="", help="dataset cache (default out/detector_data, a folder per image size)"
    )
    tr.add_argument("--epochs", type=int, default=30)
    tr.add_argument("--batch-size", type=int, default=16)
    tr.add_argument("--lr", type=float, default=2e-3)
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--threads", type=int, default=2)
    tr.add_argument("--max-minutes", type=float, default=90.0)
    tr.add_argument("--max-iters", type=int, default=0)
    tr.add_argument("--train-scenes", type=int, default=0, help="override the recipe's scene count")
    tr.add_argument("--val-scenes", type=int, default=0)
    tr.add_argument("--frames-per-scene", type=int, default=0)
    tr.add_argument("--mount-noise-deg", type=float, default=0.0, help="camera mount jitter of the training images")
    tr.add_argument("--radar-dropout", type=float, default=0.0,
                    help="probability of emptying a training sample's radar (camera-only frames)")  # fmt: skip
    tr.add_argument("--init", default="", help="start from this checkpoint (fine-tuning)")
    tr.add_argument("--no-mam", action="store_true", help="ablation: without MAM")
    tr.add_argument("--fusion", choices=("triple", "concat"), default="triple", help="concat = without fusion module")
    tr.add_argument("--camera-only", action="store_true", help="ablation: no radar branch")
    tr.add_argument("--lift", choices=("nominal", "calibrated"), default="nominal",
                    help="calibrated = the calibration-dependent baseline (image features lifted with the extrinsics)")  # fmt: skip
    tr.add_argument("--value-channel", choices=("doppler", "rcs", "both"), default="doppler",
                    help="radar raster value channel(s) after height and density (both: |doppler| and rcs)")  # fmt: skip
    tr.add_argument("--image-size", type=image_size, default=None, metavar="WxH",
                    help="network input image size (default: model.image_width x model.image_height, 160x120)")  # fmt: skip
    tr.set_defaults(func=run_train)
    parser.set_defaults(func=lambda _a: parser.print_help() or 2)


def run_eval(args) -> int:
    import torch

    from seafuse_fusion.detector.bagdata import read_bag_frames
    from seafuse_fusion.detector.infer import DEFAULT_CHECKPOINT, Detector
    from seafuse_fusion.detector.metrics import BevEvaluator

    torch.set_num_threads(args.threads)
    det = Detector.from_checkpoint(args.checkpoint or DEFAULT_CHECKPOINT, post={"score_threshold": 0.05})
    frames = read_bag_frames(args.bag)
    if not frames:
        print(f"seafuse detect eval: no camera frames with /gt/boxes in {args.bag}")
        return 1
    ev = BevEvaluator(det.cfg.classes, det.cfg.grid, det.cfg.model.nominal_hfov_deg, miou_score=0.3)
    times = []
    for f in frames:
        t0 = time.perf_counter()
        out = det.detect(f["rgb"], None if args.empty_radar else f["radar"])
        times.append(1000 * (time.perf_counter() - t0))
        ev.add(out.boxes, f["gt"])
    report = {**ev.result(), "ms_per_frame": float(np.median(times)), "bag": str(args.bag),
              "checkpoint": str(args.checkpoint or DEFAULT_CHECKPOINT), "empty_radar": bool(args.empty_radar)}  # fmt: skip
    print(f"mAP_BEV@0.5 {report['map_bev50']:.1f} %  mIoU_BEV {report['miou_bev']:.1f} %  "
          f"{report['ms_per_frame']:.1f} ms/frame  ({report['frames']} frames)  AP {report['ap_per_class']}")  # fmt: skip
    if args.report:
        Path(args.report).parent.mkdir(parents=True, exist_ok=True)
        Path(args.report).write_text(json.dumps(report, indent=2))
    return 0


def run_train(args) -> int:
    import dataclasses

    from seafuse_fusion.detector.config import DetectorConfig, TrainConfig
    from seafuse_fusion.detector.dataset import DEFAULT_ROOT, generate_split, load_frames
    from seafuse_fusion.detector.gen_data import RECIPE
    from seafuse_fusion.detector.train import train

    cfg = DetectorConfig()
    cfg = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, use_mam=not args.no_mam, fusion=args.fusion,
                                                             use_radar=not args.camera_only, lift=args.lift),
                              encoder=dataclasses.replace(cfg.encoder, value_channel=args.value_channel))  # fmt: skip
    if args.image_size is not None:
        cfg = cfg.with_image_size(*args.image_size)
    cfg.validate()
    tcfg = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, seed=args.seed, threads=args.threads,
                       max_minutes=args.max_minutes, max_iters=args.max_iters, mount_noise_deg=args.mount_noise_deg,
                       radar_dropout=args.radar_dropout, init=args.init)  # fmt: skip
    tcfg.validate()
    root = Path(args.data_root) if args.data_root else DEFAULT_ROOT
    splits = {}
    for split, scenes_arg in (("train", args.train_scenes), ("val", args.val_scenes)):
        scenes, frames = RECIPE[split]
        paths = generate_split(split, scenes_arg or scenes, args.frames_per_scene or frames, cfg=cfg, root=root)
        splits[split] = load_frames(paths)
    print(f"training on {len(splits['train'])} frames, validating on {len(splits['val'])}")
    # Every other validation frame: the per-epoch check stays cheap inside the time budget.
    _, hist = train(splits["train"], splits["val"][::2], cfg=cfg, tcfg=tcfg, out=Path(args.out))
    print(
        f"done: {hist['minutes']:.1f} min, last val mAP_BEV@0.5 {hist['val_map'][-1] if hist['val_map'] else float('nan'):.1f}"
    )
    return 0
