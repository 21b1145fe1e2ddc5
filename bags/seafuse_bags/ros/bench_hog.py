"""The starved-CPU run of `make bench-suite` (`--hog N`): busy processes beside the real-time nodes.

`BusyProcesses(n)` keeps `n` processes spinning at nice 0 (a mission planner, a video encoder)
while the suite replays. `starvation_verdict` compares the hog run with the baseline of the same
invocation per real-time node against two targets:
- p95 latency: the hog run's p95 is at most `P95_RATIO_MAX` times the baseline's;
- bounded queues: the newest processed input is never older than the baseline's worst output age
  plus what a bounded input queue can hold, (SensorDataQoS depth + 1) input periods: the reader's
  KEEP_LAST history plus the input in processing. A queue that grows without bound (stale inputs
  queued instead of dropped) makes the age grow with the run and fails it.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys

P95_RATIO_MAX = 3.0
"""Largest hog-run p95 latency, as a multiple of the baseline's."""
HOG_NICE = 0
"""Niceness of the busy processes (the nodes' default: they compete as equals)."""
_SPIN = "while True:\n    pass\n"


class BusyProcesses(contextlib.AbstractContextManager):
    """`n` Python processes spinning one core each at `HOG_NICE` until the context exits."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.procs: list[subprocess.Popen] = []
        self.nice: list[int] = []
        """Niceness each busy process got (a raise above the caller's needs privileges)."""

    def __enter__(self) -> BusyProcesses:
        for _ in range(self.n):
            proc = subprocess.Popen([sys.executable, "-c", _SPIN], preexec_fn=_set_hog_nice)
            self.procs.append(proc)
            self.nice.append(os.getpriority(os.PRIO_PROCESS, proc.pid))
        return self

    def __exit__(self, *exc) -> None:
        for proc in self.procs:
            proc.kill()
        for proc in self.procs:
            proc.wait(timeout=10)
        self.procs.clear()


def _set_hog_nice() -> None:
    with contextlib.suppress(PermissionError):
        os.setpriority(os.PRIO_PROCESS, 0, HOG_NICE)


def age_bound_ms(base_age_max_ms: float, period_s: float, depth: int) -> float:
    """Largest output age (ms) a node with a bounded input queue of `depth` can reach (module doc)."""
    return base_age_max_ms + (depth + 1) * period_s * 1000.0


def starvation_verdict(base: dict, hog: dict, periods_s: dict[str, float], depth: int) -> dict[str, dict]:
    """Per node of both runs: the hog/baseline p95 ratio, the age bound and pass/fail per target.

    `base`, `hog`: bench_suite node rows by label; `periods_s`: each node's primary input period.
    """
    out = {}
    for label in sorted(set(base) & set(hog)):
        b, h = base[label], hog[label]
        ratio = h["p95_ms"] / b["p95_ms"] if b["p95_ms"] > 0 else float("nan")
        bound = age_bound_ms(b["age_max_ms"], periods_s[label], depth)
        out[label] = {
            "p95_ratio": ratio,
            "p95_pass": bool(ratio <= P95_RATIO_MAX),
            "age_max_ms": h["age_max_ms"],
            "age_bound_ms": bound,
            "age_pass": bool(h["age_max_ms"] <= bound),
            "dropped_pct": h["dropped_pct"],
            "base_dropped_pct": b["dropped_pct"],
        }
    return out


def format_verdict(verdict: dict[str, dict], hog: int) -> list[str]:
    """The verdict as table lines (NaN compares false: a node without samples fails)."""
    lines = [
        f"starved CPU ({hog} busy process(es) at nice {HOG_NICE}) vs baseline: p95 <= {P95_RATIO_MAX:g}x, "
        "newest processed input within the bounded-queue age",
        f"{'node':<10}{'p95 x':>7}{'p95':>6}{'age max ms':>12}{'bound ms':>10}{'queue':>7}{'drop %':>8}{'base %':>8}",
    ]
    for label, v in verdict.items():
        lines.append(
            f"{label:<10}{v['p95_ratio']:>7.2f}{_mark(v['p95_pass']):>6}{v['age_max_ms']:>12.0f}"
            f"{v['age_bound_ms']:>10.0f}{_mark(v['age_pass']):>7}{v['dropped_pct']:>8.1f}{v['base_dropped_pct']:>8.1f}"
        )
    return lines


def _mark(ok: bool) -> str:
    return "pass" if ok else "FAIL"
