"""Helpers shared by the tests (paths, spinning, child processes)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
REAL_DATA = Path(os.environ.get("SEAFUSE_DATA") or SHARED / "data" / "real")
PYTHON = sys.executable


def real_data(name: str) -> Path:
    """The third-party data set `name` under $SEAFUSE_DATA (default ../shared/data/real); skips the
    calling test, with the reason, when it is absent."""
    import pytest

    path = REAL_DATA / name
    if not path.exists():
        pytest.skip(f"third-party data set {name} not found at {path} (set SEAFUSE_DATA; README, Development)")
    return path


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
