"""`seafuse recon`: train the reconstruction offline on a dataset folder or a bag, report, export.

seafuse recon fit DATA_DIR --seconds 120 --report out.json [--export DIR] [--preset full]
seafuse recon fit BAG_DIR --seconds 60 --report out.json
seafuse recon fit IMAGES_DIR --downscale 8 --seconds 120   # poses by structure from motion (pycolmap) first
seafuse recon render CHECKPOINT --pose-json pose.json --out image.png
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from seafuse_common.config import ConfigError, flatten, from_flat
from seafuse_common.paths import cli_output_path

HELP = "train / evaluate the NeRF/SDF reconstruction offline"


def _overrides(pairs: list[str]) -> dict[str, object]:
    out: dict[str, object] = {}
    for pair in pairs:
        name, sep, raw = pair.partition("=")
        if not sep:
            raise ConfigError(f"--set expects name=value, got {pair!r}")
        try:
            out[name.strip()] = json.loads(raw)
        except ValueError:  # a bare word: a string value (e.g. field.mode=sdf)
            out[name.strip()] = raw
    return out


def load_any(path: Path, *, downscale: int = 1, pose_topic: str | None = None, lidar: bool = True, sfm_dir=None):
    """(train, test, the scene box the data declares or None) of a transforms.json folder, a rosbag2 directory, or
    a folder of images alone (poses recovered by structure from motion into `sfm_dir`, default out/sfm/<name>)."""
    from seafuse_recon.data import declared_box, load_transforms
    from seafuse_recon.sfm import image_files, recover_poses

    if (path / "metadata.yaml").is_file():
        from seafuse_recon.ros.bag_data import load_bag

        return (*load_bag(path, pose_topic=pose_topic, lidar=lidar), None)
    has_transforms = any((path / name).is_file() for name in ("transforms.json", "transforms_train.json"))
    if not has_transforms and path.is_dir() and image_files(path):
        out = Path(sfm_dir) if sfm_dir else cli_output_path(f"out/sfm/{path.resolve().name}")
        print(f"seafuse recon fit: {path} has images and no transforms.json: structure from motion", file=sys.stderr)
        result = recover_poses(path, out)
        print(f"seafuse recon fit: {len(result.registered)} of {len(result.registered) + len(result.unregistered)} "
              f"images posed in {result.seconds:.0f} s, wrote {result.transforms_path}", file=sys.stderr)  # fmt: skip
        path = out
    train, test = load_transforms(path, downscale=downscale, min_frames=3)
    return train, test, declared_box(path, train)


def build_config(preset: str | None, sets: list[str]):
    from seafuse_recon.config import PRESETS, ReconConfig

    values = dict(PRESETS[preset]) if preset else {}
    values.update(_overrides(sets))
    return from_flat(ReconConfig, values)


def fit(args) -> int:
    import torch

    from seafuse_recon.data import DatasetError
    from seafuse_recon.trainer import Trainer

    try:
        build_config(args.preset, args.set)  # a bad --set fails before the images load
        train, test, box = load_any(Path(args.data), downscale=args.downscale, pose_topic=args.pose_topic,
                                    sfm_dir=args.sfm_dir)  # fmt: skip
        # A capture that declares where its content lies is bounded: the grid keeps only the opaque cells.
        preset = args.preset or ("bounded" if box is not None else None)
        config = build_config(preset, args.set)
    except (ConfigError, DatasetError, OSError) as exc:
        print(f"seafuse recon fit: {exc}", file=sys.stderr)
        return 2
    if box is not None:
        print(f"seafuse recon fit: the transforms.json declares its scene box (aabb_scale): training in it, "
              f"profile {preset}", file=sys.stderr)  # fmt: skip
    torch.set_num_threads(config.threads)
    trainer = Trainer.from_frames(config, train, model=args.model, aabb=box)
    trainer.fit(seconds=args.seconds, max_steps=args.max_steps)
    result = trainer.evaluate(test) if test else None
    report = {
        "data": str(args.data),
        "model": args.model,
        "preset": preset,
        "scene_box": "declared (aabb_scale)" if box is not None else "measured",
        "psnr": result.psnr if result else float("nan"),
        "ssim": result.ssim if result else float("nan"),
        "depth_error_m": result.depth_error_m if result else float("nan"),
        "train_seconds": trainer.train_seconds,
        "rays_per_second": trainer.rays_per_second,
        "steps": trainer.step_count,
        "train_frames": len(train),
        "test_frames": len(test),
        "config": flatten(config),
    }
    if args.export:
        from seafuse_recon.exporter import export_all

        report["export"] = export_all(trainer, Path(args.export))
    if args.checkpoint:
        trainer.save(args.checkpoint)
        report["checkpoint"] = str(args.checkpoint)
    text = json.dumps(report, indent=2, default=float)
    if args.report:
        Path(args.report).parent.mkdir(parents=True, exist_ok=True)
        Path(args.report).write_text(text)
    print(
        json.dumps(
            {k: report[k] for k in ("psnr", "ssim", "depth_error_m", "train_seconds", "rays_per_second", "steps")}
        )
    )
    return 0


def render(args) -> int:
    import cv2

    from seafuse_recon.checkpoint import CheckpointError
    from seafuse_recon.trainer import Trainer

    try:
        trainer = Trainer.load(args.checkpoint)
    except CheckpointError as exc:
        print(f"seafuse recon render: {exc}", file=sys.stderr)
        return 1
    pose = json.loads(Path(args.pose_json).read_text())
    c2w = np.asarray(pose["c2w"], dtype=np.float64)
    out = trainer.render_image(np.asarray(pose["intrinsics"]), c2w, int(pose["width"]), int(pose["height"]))
    cv2.imwrite(str(args.out), (out["rgb"][:, :, ::-1] * 255).astype(np.uint8))
    np.save(Path(args.out).with_suffix(".depth.npy"), out["depth"])
    return 0


def add_parser(parser) -> None:
    sub = parser.add_subparsers(dest="recon_command", metavar="ACTION")
    p = sub.add_parser("fit", help="train on a transforms.json folder or a bag directory, report held-out metrics")
    p.add_argument("data", help="dataset folder (transforms.json / transforms_train.json), rosbag2 directory, "
                   "or a folder of images (posed by structure from motion first)")  # fmt: skip
    p.add_argument("--sfm-dir", help="where structure from motion writes transforms.json (default out/sfm/<name>)")
    p.add_argument("--seconds", type=float, default=60.0, help="training time budget (optimisation only)")
    p.add_argument("--max-steps", type=int, default=None, help="stop after this many steps")
    p.add_argument("--report", type=cli_output_path, help="write the JSON report here")
    p.add_argument("--export", help="write mesh.ply and cloud.ply into this folder")
    p.add_argument("--checkpoint", help="save a checkpoint here")
    p.add_argument("--preset", choices=["bounded", "density", "full", "sdf", "sdf_lidar"], default=None)
    p.add_argument("--model", choices=["hash", "vanilla"], default="hash", help="vanilla = PE NeRF baseline")
    p.add_argument("--set", action="append", default=[], help="config override name=value (dotted)")
    p.add_argument("--downscale", type=int, default=1, help="integer image downscale (dataset folders)")
    p.add_argument("--pose-topic", default=None, help="bag pose topic (default /gt/camera/pose if present)")
    p.set_defaults(func=fit)
    r = sub.add_parser("render", help="render a view from a checkpoint")
    r.add_argument("checkpoint")
    r.add_argument(
        "--pose-json", required=True, help="JSON with c2w (4x4 optical), intrinsics [fx,fy,cx,cy], width, height"
    )
    r.add_argument("--out", type=cli_output_path, required=True)
    r.set_defaults(func=render)
    parser.set_defaults(func=lambda _a: (parser.print_help(), 2)[1])
