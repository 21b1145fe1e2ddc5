"""Confinement of files written by services and CLIs to a configured output directory.

A path given by a caller (a service request, a parameter, a CLI flag) is resolved against the
output directory; anything that would land outside it — `..` components that climb out, an
absolute path elsewhere, a symlink pointing out — is refused with PathEscapeError.

CLIs confine their outputs when SEAFUSE_OUTPUT_ROOT is set (always the case for processes the
launcher and the demo start); services always confine to their node's configured directory.
"""

from __future__ import annotations

import os
from pathlib import Path

OUTPUT_ROOT_ENV = "SEAFUSE_OUTPUT_ROOT"
DATA_ENV = "SEAFUSE_DATA"
"""Folder of the third-party data sets (srif/, astyx_hires2019/, ...); default ../shared/data/real."""
REPO_ROOT = Path(__file__).resolve().parents[2]


def config_file(path: str | os.PathLike) -> Path:
    """A configuration file parameter -> its file: a path as given, or (a bare name that does not
    exist from the working directory) the file of that name in ros_ws/config."""
    path = Path(path)
    if path.is_absolute() or path.exists() or len(path.parts) != 1:
        return path
    return REPO_ROOT / "ros_ws" / "config" / path


def real_data_dir() -> Path:
    """Where the third-party data sets live: $SEAFUSE_DATA, else ../shared/data/real beside the repository."""
    return Path(os.environ.get(DATA_ENV) or REPO_ROOT.parent / "shared" / "data" / "real")


class PathEscapeError(ValueError):
    """A requested output path lies outside the allowed output directory."""


def confined_path(root: str | os.PathLike, requested: str | os.PathLike) -> Path:
    """Resolve `requested` (relative to `root`, or absolute) and return it if it lies in `root`."""
    root_path = Path(root).resolve()
    req = Path(requested)
    if ".." in req.parts:
        raise PathEscapeError(f"{requested}: '..' is not allowed in output paths")
    candidate = (req if req.is_absolute() else root_path / req).resolve()
    if candidate != root_path and root_path not in candidate.parents:
        raise PathEscapeError(f"{requested}: outside the output directory {root_path}")
    return candidate


def cli_output_path(requested: str) -> Path:
    """argparse `type=` for CLI output flags: confined to $SEAFUSE_OUTPUT_ROOT when it is set."""
    root = os.environ.get(OUTPUT_ROOT_ENV)
    if not root:
        return Path(requested)
    try:
        return confined_path(root, requested)
    except PathEscapeError as exc:
        import argparse

        raise argparse.ArgumentTypeError(str(exc)) from None
