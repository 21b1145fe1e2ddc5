"""The `seafuse` command line: one entry point, subcommands provided by each package.

A package registers a subcommand as an entry point in the group ``seafuse.cli`` (name = the
subcommand, value = ``module:add_parser``), as ros2cli finds its verbs, so this package names no
other. ``add_parser(parser)`` fills an argparse parser whose ``func`` default runs the subcommand;
the module's ``HELP`` is its one-line help. Only the subcommand asked for is imported, so
``seafuse bag ...`` stays fast and one broken subcommand does not take the others down.
"""

from __future__ import annotations

import argparse
import sys
from importlib.metadata import EntryPoint, entry_points

GROUP = "seafuse.cli"


def subcommands() -> dict[str, EntryPoint]:
    """Installed subcommands by name (sorted)."""
    return {ep.name: ep for ep in sorted(entry_points(group=GROUP), key=lambda ep: ep.name)}


def _not_ready(name: str, reason: str):
    def run(_args) -> int:
        print(f"seafuse {name}: not available in this build ({reason})", file=sys.stderr)
        return 2

    return run


def build_parser(argv_hint: list[str] | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="seafuse", description="SeaFuse perception suite for USV/ROV/UAV.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = argv_hint[0] if argv_hint else None
    for name, ep in subcommands().items():
        if wanted not in (None, "-h", "--help") and wanted != name:
            sub.add_parser(name)  # listed, not loaded
            continue
        try:
            add_parser = ep.load()
            help_text = getattr(sys.modules[ep.module], "HELP", None)
            add_parser(sub.add_parser(name, help=help_text, description=help_text))
        except (ImportError, AttributeError) as exc:
            p = sub.add_parser(name, help="[unavailable]")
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
