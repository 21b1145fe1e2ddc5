"""python -m seafuse_fusion.detector.gen_data: render the train/val/test harbor splits into the cache."""

from __future__ import annotations

import argparse

from seafuse_fusion.detector.cli import image_size
from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.dataset import DEFAULT_ROOT, generate_split

# The data recipe of the shipped checkpoint (scenes x frames per split, 1 Hz sampling).
RECIPE = {"train": (120, 20), "val": (8, 20), "test": (16, 20)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--root", default=str(DEFAULT_ROOT))
    parser.add_argument("--splits", nargs="+", default=["test", "val", "train"])
    parser.add_argument("--scenes", type=int, default=0, help="override the scene count of every split")
    parser.add_argument("--image-size", type=image_size, default=None, metavar="WxH",
                        help="network input image size of the cache (default 160x120)")  # fmt: skip
    args = parser.parse_args(argv)
    cfg = DetectorConfig()
    if args.image_size is not None:
        cfg = cfg.with_image_size(*args.image_size)
    for split in args.splits:
        scenes, frames = RECIPE[split]
        generate_split(split, args.scenes or scenes, frames, cfg=cfg, root=args.root)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
