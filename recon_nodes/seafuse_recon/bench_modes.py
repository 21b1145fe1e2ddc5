"""Density or SDF for the suites: each LiDAR suite's shipped bag trained as its trainer runs it (profile
`budget`, navigation poses /camera/pose, LiDAR depth, the box measured with frames.box_margin), once per
field mode at equal time; held-out PSNR / SSIM / depth error on every 8th frame.

    python -m seafuse_recon.bench_modes [--seconds 60] [--threads 1] [--out out/bench_recon_modes.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from seafuse_common.config import from_flat
from seafuse_recon.config import ReconConfig, profile_values
from seafuse_recon.data import scene_box
from seafuse_recon.ros.bag_data import load_bag
from seafuse_recon.trainer import Trainer

ROOT = Path(__file__).resolve().parents[2]
SUITE_BAGS = {"uav": "tidal_flat", "usv": "harbor"}
"""Suite -> its shipped bag."""


def suite_trainer(bag: str, values: dict) -> tuple[Trainer, list, list]:
    """(trainer, train frames, held-out frames) of a shipped bag as its suite's trainer holds them: profile `budget`
    with `values` over it, nav poses, LiDAR depth, the box measured with frames.box_margin; not trained yet."""
    train, test = load_bag(ROOT / "bags" / "data" / bag, ambient=False, pose_topic="/camera/pose")
    config = from_flat(ReconConfig, {**profile_values("budget"), **values})
    trainer = Trainer(config, aabb=scene_box(train, margin=config.frames.box_margin),
                      capacity=config.frames.max_keyframes + 1)  # fmt: skip
    for frame in train:
        trainer.add_frame(frame)
    return trainer, train, test


def run(bag: str, mode: str, *, seconds: float) -> dict:
    trainer, _, test = suite_trainer(bag, {"field.mode": mode})
    trainer.fit(seconds=seconds)
    result = trainer.evaluate(test)
    return {"bag": bag, "mode": mode, "seconds": seconds, "steps": trainer.step_count, "psnr": result.psnr,
            "ssim": result.ssim, "depth_error_m": result.depth_error_m}  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="training time per run, seconds")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (the suites run 1)")
    parser.add_argument("--out", default=str(ROOT / "out" / "bench_recon_modes.json"))
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    rows = [run(bag, mode, seconds=args.seconds) for bag in SUITE_BAGS.values() for mode in ("density", "sdf")]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(rows, indent=2, default=float))
    print("\nbag          mode      steps  PSNR    SSIM   depth_err")
    for r in rows:
        print(
            f"{r['bag']:12s} {r['mode']:8s} {r['steps']:6d} {r['psnr']:6.2f} {r['ssim']:6.3f} {r['depth_error_m']:9.2f}"
        )
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
