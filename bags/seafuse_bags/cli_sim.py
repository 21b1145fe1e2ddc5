"""`seafuse sim SCENE --out BAG_DIR --seconds N --seed S`: write a simulated bag with ground truth.

seafuse sim harbor --out out/harbor --seconds 10 --seed 3
seafuse sim tidal_flat --out out/tf --rate 5 --set altitude=80 --set camera.width=640
seafuse sim underwater --out out/uw --preset shipped --set object=blade
seafuse sim shipped                # regenerate bags/data/<scene>/ (fixed seeds, see sim/presets.py)
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from seafuse_common.paths import cli_output_path

HELP = "generate a simulated sensor bag with ground truth"

SCENE_NAMES = ("tidal_flat", "harbor", "underwater")
SHIPPED_DIR = Path(__file__).resolve().parents[1] / "data"


def add_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", choices=(*SCENE_NAMES, "shipped"), help="scene to simulate, or 'shipped'")
    parser.add_argument(
        "--out",
        "-o",
        type=cli_output_path,
        help="bag directory to create (for 'shipped': parent folder, default bags/data)",
    )
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated duration (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    parser.add_argument("--rate", type=float, default=10.0, help="frame rate of every sensor, Hz (default 10)")
    parser.add_argument("--preset", choices=("default", "shipped"), default="default", help="resolution preset")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE", help="config override"
    )
    parser.add_argument("--no-compress", action="store_true", help="disable zstd chunk compression")
    parser.set_defaults(func=run)


def make_shipped(out: Path = SHIPPED_DIR, scenes: list[str] | None = None) -> list[Path]:
    """Write the shipped bags to out/<scene>/ (replacing existing ones) with the fixed recipes."""
    from seafuse_bags.ros.sim_writer import write_scene_bag
    from seafuse_bags.sim import make_scene
    from seafuse_bags.sim.presets import SHIPPED, preset_config

    written = []
    for name in scenes or list(SHIPPED):
        seed, seconds, rate = SHIPPED[name]
        path = Path(out) / name
        if path.exists():
            shutil.rmtree(path)
        scene = make_scene(name, seed=seed, config=preset_config(name, "shipped"))
        result = write_scene_bag(scene, path, seconds=seconds, rate_hz=rate)
        size = sum(f.stat().st_size for f in path.iterdir()) / 1e6
        print(f"{name}: seed {seed}, {seconds:g} s at {rate:g} Hz, {result['messages']} messages, {size:.1f} MB")
        written.append(path)
    return written


def run(args) -> int:
    from seafuse_bags.bagio import BagError
    from seafuse_bags.ros.sim_writer import write_scene_bag
    from seafuse_bags.sim import make_scene
    from seafuse_bags.sim.overrides import apply_overrides
    from seafuse_bags.sim.presets import preset_config
    from seafuse_common.config import ConfigError

    if args.scene == "shipped":
        make_shipped(Path(args.out) if args.out else SHIPPED_DIR)
        return 0
    if not args.out:
        print("seafuse sim: --out BAG_DIR is required", file=sys.stderr)
        return 2
    if args.seconds <= 0 or args.rate <= 0:
        print("seafuse sim: --seconds and --rate must be > 0", file=sys.stderr)
        return 2
    try:
        config = apply_overrides(preset_config(args.scene, args.preset), args.overrides)
        scene = make_scene(args.scene, seed=args.seed, config=config)
        t0 = time.perf_counter()
        compress = not args.no_compress
        result = write_scene_bag(scene, args.out, seconds=args.seconds, rate_hz=args.rate, compression=compress)
    except (ConfigError, BagError) as exc:
        print(f"seafuse sim: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {result['messages']} messages to {result['path']} in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="python -m seafuse_bags.cli_sim")
    add_parser(parser)
    a = parser.parse_args()
    sys.exit(a.func(a))
