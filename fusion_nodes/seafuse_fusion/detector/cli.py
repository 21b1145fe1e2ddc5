"""`seafuse detect`: train the RCF-Free detector, evaluate it on a bag with /gt/boxes."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from seafuse_common.paths import cli_output_path

HELP = "RCF-Free BEV detection: evaluate, train"


def image_size(text: str) -> tuple[int, int]:
    """'320x240' -> (320, 240); argparse type of --image-size."""
    width, sep, height = text.lower().partition("x")
    if not sep or not width.isdigit() or not height.isdigit() or int(width) < 8 or int(height) < 8:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, e.g. 320x240, got {text!r}")
    return int(width), int(height)


def add_parser(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="detect_command", metavar="ACTION")
    ev = sub.add_parser(
        "eval", help="AP_BEV / AP_3D / mIoU_BEV / ms_per_frame on a bag with /gt/boxes or an Astyx folder"
    )
    ev.add_argument("source", help="rosbag2 directory with /camera/image_raw, /radar/points, /gt/boxes; "
                    "with --format astyx an Astyx HiRes2019 folder")  # fmt: skip
    ev.add_argument("--format", choices=("bag", "astyx"), default="bag", help="what SOURCE is (default: bag)")
    ev.add_argument("--frames", default="", help="Astyx frame numbers, e.g. 240-299 (default: every frame)")
    ev.add_argument("--checkpoint", default="",
                    help="default: the Astyx checkpoint for Astyx data (a folder or an imported bag), else the shipped one")  # fmt: skip
    ev.add_argument("--report", type=cli_output_path, help="write the JSON report here")
    ev.add_argument("--empty-radar", action="store_true", help="ignore the radar (camera-only run)")
    ev.add_argument("--threads", type=int, default=2)
    ev.set_defaults(func=run_eval)
    tr = sub.add_parser("train", help="train a checkpoint on the simulated harbor dataset or an Astyx folder")
    tr.add_argument(
        "--out",
        type=cli_output_path,
        required=True,
        help="checkpoint path (.pt); curves .png and .history.json beside it",
    )
    tr.add_argument(
        "--data-root", default="", help="dataset cache (default out/detector_data, a folder per image size)"
    )
    tr.add_argument("--format", choices=("sim", "astyx"), default="sim",
                    help="training data: simulated harbor scenes (rendered or reused) or an Astyx HiRes2019 folder")  # fmt: skip
    tr.add_argument("--data", default="", help="the Astyx folder (default: $SEAFUSE_DATA/astyx_hires2019)")
    tr.add_argument("--train-frames", default="0-239", help="Astyx frames to train on")
    tr.add_argument("--val-frames", default="240-299", help="Astyx frames of the per-epoch validation curve")
    tr.add_argument("--profile", default="", help="network profile (default: astyx with --format astyx)")
    tr.add_argument("--epochs", type=int, default=30)
    tr.add_argument("--batch-size", type=int, default=16)
    tr.add_argument("--lr", type=float, default=2e-3)
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--threads", type=int, default=2)
    tr.add_argument("--max-minutes", type=float, default=90.0)
    tr.add_argument("--max-iters", type=int, default=0)
    tr.add_argument("--val-every", type=int, default=1, help="validate every this many epochs")
    tr.add_argument("--train-scenes", type=int, default=0, help="override the recipe's scene count")
    tr.add_argument("--val-scenes", type=int, default=0)
    tr.add_argument("--frames-per-scene", type=int, default=0)
    tr.add_argument("--mount-noise-deg", type=float, default=0.0, help="camera mount jitter of the training images")
    tr.add_argument("--radar-dropout", type=float, default=0.0,
                    help="probability of emptying a training sample's radar (camera-only frames)")  # fmt: skip
    tr.add_argument("--scene-rotation-deg", type=float, default=0.0,
                    help="turn each training scene (radar, boxes, image) by up to this angle about z (real rigs)")  # fmt: skip
    tr.add_argument("--point-dropout", type=float, default=0.0,
                    help="drop up to this fraction of each training sample's radar points")  # fmt: skip
    tr.add_argument("--objectness", choices=("balanced", "quality_focal"), default="balanced",
                    help="objectness loss: balanced BCE or the quality focal loss")  # fmt: skip
    tr.add_argument("--init", default="", help="start from this checkpoint (fine-tuning)")
    tr.add_argument("--ema-decay", type=float, default=0.0,
                    help="validate and save an exponential moving average of the weights (0 = the last step's)")  # fmt: skip
    tr.add_argument("--no-mam", action="store_true", help="ablation: without MAM")
    tr.add_argument("--fusion", choices=("triple", "concat"), default="triple", help="concat = without fusion module")
    tr.add_argument("--camera-only", action="store_true", help="ablation: no radar branch")
    tr.add_argument("--radar-only", action="store_true", help="radar-only network: no image branch")
    tr.add_argument("--lift", choices=("nominal", "calibrated"), default="nominal",
                    help="calibrated = the calibration-dependent baseline (image features lifted with the extrinsics)")  # fmt: skip
    tr.add_argument("--value-channel", choices=("doppler", "rcs", "both"), default=None,
                    help="radar raster value channel(s) after height and density (both: |doppler| and rcs); "
                    "default: the profile's (doppler for the simulator)")  # fmt: skip
    tr.add_argument("--image-size", type=image_size, default=None, metavar="WxH",
                    help="network input image size (default: model.image_width x model.image_height, 160x120)")  # fmt: skip
    tr.set_defaults(func=run_train)
    parser.set_defaults(func=lambda _a: parser.print_help() or 2)


def run_eval(args) -> int:
    import torch

    from seafuse_fusion.detector.evaluate import score
    from seafuse_fusion.detector.infer import Detector, default_checkpoint

    torch.set_num_threads(args.threads)
    checkpoint = args.checkpoint or default_checkpoint(args.source, astyx=args.format == "astyx")
    det = Detector.from_checkpoint(checkpoint, post={"score_threshold": 0.05})
    try:
        samples, frames, skipped = (_astyx_samples if args.format == "astyx" else _bag_samples)(args, det.cfg)
    except ValueError as exc:  # AstyxError, a bad --frames range
        print(f"seafuse detect eval: {exc}")
        return 2
    if not frames:
        print(f"seafuse detect eval: no camera frames with ground truth in {args.source}")
        return 1
    preds, times = [], []
    for decode_image, radar in samples:
        t0 = time.perf_counter()  # end to end: image decoding, radar encoding, network, decoding and NMS
        preds.append(det.detect(decode_image(), None if args.empty_radar else radar).boxes)
        times.append(1000 * (time.perf_counter() - t0))
    # The node publishes from its own score threshold, with far fewer boxes through NMS: timed apart.
    node = Detector.from_checkpoint(checkpoint)
    node_ms = []
    for decode_image, radar in samples:
        t0 = time.perf_counter()
        node.detect(decode_image(), None if args.empty_radar else radar)
        node_ms.append(1000 * (time.perf_counter() - t0))
    report = {**score(preds, frames, det.cfg, miou_score=0.3), "ms_per_frame": float(np.median(times)),
              "ms_per_frame_node": float(np.median(node_ms)), "ms_per_frame_node_p95": float(np.percentile(node_ms, 95)),
              "node_score_threshold": node.cfg.post.score_threshold, "source": str(args.source),
              "format": args.format, "checkpoint": str(checkpoint), "empty_radar": bool(args.empty_radar)}  # fmt: skip
    if skipped:
        report["frames_skipped"] = skipped
    line = " ".join(f"{k}={v:.1f}" for k, v in report["ap_bev50"].items())
    print(f"mAP_BEV@0.5 {report['map_bev50']:.1f} %  mIoU_BEV {report['miou_bev']:.1f} %  ({report['frames']} frames)  "
          f"AP_BEV@0.5 {line}\n  end to end: {report['ms_per_frame']:.1f} ms/frame at score >= 0.05 (scoring), "
          f"{report['ms_per_frame_node']:.1f} ms (p95 {report['ms_per_frame_node_p95']:.1f}) at the node's "
          f"{report['node_score_threshold']}")  # fmt: skip
    for name, levels in report.get("ap_bev50_by_difficulty", {}).items():
        print(f"  {name}: AP_BEV@0.5 easy / moderate / hard " + " / ".join(f"{v:.1f}" for v in levels.values())
              + f", AP_3D@0.5 {report['ap3d50'][name]:.1f}")  # fmt: skip
    if args.report:
        Path(args.report).parent.mkdir(parents=True, exist_ok=True)
        Path(args.report).write_text(json.dumps(report, indent=2))
    return 0


def _bag_samples(args, cfg) -> tuple[list, list[dict], list[str]]:
    """(decode, radar) per image of a bag with ground truth, the frames to score, no skipped frame."""
    from seafuse_fusion.detector.bagdata import read_bag_frames

    frames = read_bag_frames(args.source, classes=cfg.classes, intensity_field=cfg.encoder.intensity_field)
    return [(lambda rgb=f["rgb"]: rgb, f["radar"]) for f in frames], frames, []


def _astyx_samples(args, cfg) -> tuple[list, list[dict], list[str]]:
    """(decode, radar) per Astyx frame, where decode turns the JPEG bytes into RGB as the node decodes
    compressed input; the frames to score; one message per frame skipped for a missing or unreadable file."""
    from seafuse_bags.astyx import frame_numbers, parse_frames
    from seafuse_common.images import decode_image
    from seafuse_fusion.detector.astyx_data import load_records

    indices = parse_frames(args.frames) if args.frames else frame_numbers(args.source)
    frames, skipped = load_records(args.source, indices, cfg)
    samples, size = [], (cfg.model.image_width, cfg.model.image_height)
    for f in frames:
        jpeg = np.fromfile(Path(args.source) / "camera_front" / f"{f['index']:06d}.jpg", np.uint8)
        samples.append((lambda data=jpeg: decode_image(data, min_size=size)[:, :, ::-1], f["radar"]))
    return samples, frames, skipped


def run_train(args) -> int:
    import dataclasses

    from seafuse_fusion.detector.config import DetectorConfig, TrainConfig, load_profile
    from seafuse_fusion.detector.train import train

    profile = args.profile or ("astyx" if args.format == "astyx" else "")
    cfg = load_profile(profile) if profile else DetectorConfig()
    cfg = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, use_mam=not args.no_mam, fusion=args.fusion,
                                                             use_radar=not args.camera_only,
                                                             use_camera=not args.radar_only, lift=args.lift))  # fmt: skip
    if args.value_channel is not None:
        cfg = dataclasses.replace(cfg, encoder=dataclasses.replace(cfg.encoder, value_channel=args.value_channel))
    if args.image_size is not None:
        cfg = cfg.with_image_size(*args.image_size)
    cfg.validate()
    tcfg = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, seed=args.seed, threads=args.threads,
                       max_minutes=args.max_minutes, max_iters=args.max_iters, mount_noise_deg=args.mount_noise_deg,
                       radar_dropout=args.radar_dropout, init=args.init, val_every=args.val_every,
                       scene_rotation_deg=args.scene_rotation_deg, point_dropout=args.point_dropout,
                       objectness=args.objectness, ema_decay=args.ema_decay)  # fmt: skip
    tcfg.validate()
    train_frames, val_frames = (_astyx_splits if args.format == "astyx" else _sim_splits)(args, cfg)
    print(f"training on {len(train_frames)} frames, validating on {len(val_frames)}")
    _, hist = train(train_frames, val_frames, cfg=cfg, tcfg=tcfg, out=Path(args.out))
    print(
        f"done: {hist['minutes']:.1f} min, last val mAP_BEV@0.5 {hist['val_map'][-1] if hist['val_map'] else float('nan'):.1f}"
    )
    return 0


def _sim_splits(args, cfg) -> tuple[list[dict], list[dict]]:
    from seafuse_fusion.detector.dataset import DEFAULT_ROOT, generate_split, load_frames
    from seafuse_fusion.detector.gen_data import RECIPE

    root = Path(args.data_root) if args.data_root else DEFAULT_ROOT
    splits = {}
    for split, scenes_arg in (("train", args.train_scenes), ("val", args.val_scenes)):
        scenes, frames = RECIPE[split]
        paths = generate_split(split, scenes_arg or scenes, args.frames_per_scene or frames, cfg=cfg, root=root)
        splits[split] = load_frames(paths)
    # Every other validation frame: the per-epoch check stays cheap inside the time budget.
    return splits["train"], splits["val"][::2]


def _astyx_splits(args, cfg) -> tuple[list[dict], list[dict]]:
    from seafuse_bags.astyx import parse_frames
    from seafuse_common.paths import real_data_dir
    from seafuse_fusion.detector.astyx_data import load_records

    root = Path(args.data) if args.data else real_data_dir() / "astyx_hires2019"
    train_frames, _ = load_records(root, parse_frames(args.train_frames), cfg)
    val_frames, _ = load_records(root, parse_frames(args.val_frames), cfg) if args.val_frames else ([], [])
    return train_frames, val_frames
