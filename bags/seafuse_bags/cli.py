"""The `seafuse` command line: one entry point, subcommands provided by each package.

Each subcommand lives in its own module exposing ``add_parser(subparsers)``, which registers an
argparse parser whose ``func`` default runs it. Modules are imported lazily so that
``seafuse --help`` stays fast and one broken subcommand does not take the others down.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module providing add_parser, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "bag": ("seafuse_bags.cli_bag", "record, play, inspect and import MCAP bags"),
    "sim": ("seafuse_bags.cli_sim", "generate a simulated sensor bag with ground truth"),
    "recon": ("seafuse_recon.cli", "train / evaluate the NeRF/SDF reconstruction offline"),
    "match": ("seafuse_fusion.matcher.cli", "cross-modal matching: evaluate, match a pair, train"),
    "detect": ("seafuse_fusion.detector.cli", "RCF-Free BEV detection: evaluate, train"),
    "icp": ("seafuse_fusion.icp.cli", "point cloud registration and odometry"),
    "launch": ("seafuse_bags.launch", "start a suite of nodes from a YAML file"),
    "demo": ("seafuse_fusion.suite.demo", "run the end-to-end demo and write a report"),
}


def _not_ready(name: str, reason: str):
    def run(_args) -> int:
        print(f"seafuse {name}: not available in this build ({reason})", file=sys.stderr)
        return 2

    return run


def build_parser(argv_hint: list[str] | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="seafuse", description="SeaFuse perception suite for USV/ROV/UAV.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = argv_hint[0] if argv_hint else None
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        if wanted not in (None, "-h", "--help") and wanted != name:
            sub.add_parser(name, help=help_text)  # listed, not loaded
            continue
        try:
            module = importlib.import_module(module_name)
            module.add_parser(sub.add_parser(name, help=help_text, description=help_text))
        except (ImportError, AttributeError) as exc:
            p = sub.add_parser(name, help=f"{help_text} [unavailable]")
            p.set_defaults(func=_not_ready(name, str(exc)))
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0 if not argv else 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
