"""Helpers shared by the tests (paths, spinning, child processes)."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
REAL_DATA = Path(os.environ.get("SEAFUSE_DATA") or SHARED / "data" / "real")
PYTHON = sys.executable


DATA_SKIP = "third-party data not found"
"""Start of the skip reason of every test that needs a data set absent here (counted at the end of a run)."""


def data_path(relative: str) -> Path:
    """A path inside the third-party data folder ($SEAFUSE_DATA, default ../shared/data/real), unchecked."""
    return REAL_DATA / relative


def _missing(relative: str) -> str:
    return f"{DATA_SKIP}: {data_path(relative)} (set SEAFUSE_DATA; README, Development)"


def requires_data(relative: str):
    """pytest mark: skip the test, with the reason, when `relative` is absent from the data folder."""
    import pytest

    return pytest.mark.skipif(not data_path(relative).exists(), reason=_missing(relative))


def real_data(relative: str) -> Path:
    """`data_path(relative)`; skips the calling test, with the reason, when it is absent."""
    import pytest

    if not data_path(relative).exists():
        pytest.skip(_missing(relative))
    return data_path(relative)


def spin_until(executor, predicate, timeout_s: float) -> bool:
    """Spin `executor` until predicate() is true or the timeout passes; returns predicate()."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.05)
    return bool(predicate())


def start_process(args: list[str], **kwargs) -> subprocess.Popen:
    """Start a child process with this environment (same ROS_DOMAIN_ID), output captured."""
    return subprocess.Popen(
        args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ.copy(), **kwargs
    )


@contextlib.contextmanager
def tmpfs(mount_point: Path, size_mib: int):
    """Mount a tmpfs of size_mib MiB on mount_point (created) for the block, unmount afterwards; skip the
    test with the reason when it cannot be mounted (needs root)."""
    import pytest

    mount_point.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_mib}m", "tmpfs", str(mount_point)],
                          capture_output=True, text=True)  # fmt: skip
    if done.returncode != 0:
        pytest.skip(f"cannot mount a {size_mib} MiB tmpfs (needs root): {done.stderr.strip()}")
    try:
        yield mount_point
    finally:
        subprocess.run(["umount", "-l", str(mount_point)], check=True)
