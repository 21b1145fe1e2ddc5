"""`make soak`: accelerated looped replay of a shipped bag through all four nodes.

Runs for `--minutes` (default 20) with the bag looping at `--rate` (default 4x). Every looped
restart jumps the stamps back, which the nodes treat as a reset (maps, buffers and pairing
queues cleared). Afterwards: RSS growth after warm-up (first `--warmup-frac` of the run) per
node, open file descriptors and threads at the end vs after warm-up, and the RSS curve as PNG.
Targets: RSS growth < 10 % after warm-up, no growth in fds or threads (beyond a transient 2).

    python -m seafuse_bags.ros.soak [--minutes 20] [--rate 4] [--bag bags/data/harbor] [--out out/soak]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from seafuse_bags.rig import configure_for_rig
from seafuse_bags.ros.replay import replay_through_suite
from seafuse_ros.launcher import load_suite

ROOT = Path(os.environ.get("SEAFUSE_ROOT", Path(__file__).resolve().parents[3]))


def growth(samples, warmup_frac: float) -> dict:
    """RSS / fd / thread figures of one node's samples after its warm-up."""
    if len(samples) < 4:
        return {"samples": len(samples)}
    t_end = samples[-1].t_s
    after = [s for s in samples if s.t_s >= warmup_frac * t_end]
    head, tail = after[: max(1, len(after) // 10)], after[-max(1, len(after) // 10) :]
    rss0, rss1 = np.median([s.rss_mb for s in head]), np.median([s.rss_mb for s in tail])
    return {
        "samples": len(samples),
        "rss_mb_after_warmup": float(rss0),
        "rss_mb_end": float(rss1),
        "rss_growth_pct": float(100.0 * (rss1 - rss0) / rss0),
        "fds_after_warmup": int(head[0].fds),
        "fds_end": int(tail[-1].fds),
        "threads_after_warmup": int(head[0].threads),
        "threads_end": int(tail[-1].threads),
    }


def plot(samples: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for label, series in samples.items():
        ax.plot([s.t_s / 60 for s in series], [s.rss_mb for s in series], label=label)
    ax.set_xlabel("minutes")
    ax.set_ylabel("RSS (MB)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bag", default=str(ROOT / "bags" / "data" / "harbor"))
    parser.add_argument("--minutes", type=float, default=20.0)
    parser.add_argument("--rate", type=float, default=4.0)
    parser.add_argument("--warmup-frac", type=float, default=0.25)
    parser.add_argument("--out", default=str(ROOT / "out" / "soak"))
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    suite = load_suite(ROOT / "ros_ws" / "config" / "suite_demo.yaml")
    configure_for_rig(suite, args.bag)
    for spec in suite.nodes:
        if spec.label == "recon":
            spec.parameters["steps_per_keyframe"] = 0
    bag_span_s = 10.0  # shipped bags are 10 s; loops = duration / (span / rate)
    loops = max(1, int(args.minutes * 60 / (bag_span_s / args.rate)))
    result = replay_through_suite(
        args.bag, suite, out / "outputs_soak", record_regex=r"^/icp/odom$", lockstep=False, rate=args.rate,
        loop=True, max_loops=loops, settle_s=1.0,
    )  # fmt: skip
    report = {label: growth(series, args.warmup_frac) for label, series in result.monitor.samples.items()}
    plot(result.monitor.samples, out / "soak_rss.png")
    print(
        f"soak: {result.wall_s / 60:.1f} min, {result.play.loops} loops, {result.play.sent} messages, launcher exit {result.launcher_exit}"
    )
    print(f"{'node':<10}{'RSS0 MB':>9}{'RSS1 MB':>9}{'growth %':>10}{'fds':>10}{'threads':>10}")
    for label, g in report.items():
        if "rss_growth_pct" in g:
            print(f"{label:<10}{g['rss_mb_after_warmup']:>9.0f}{g['rss_mb_end']:>9.0f}{g['rss_growth_pct']:>10.1f}"
                  f"{g['fds_after_warmup']:>5}->{g['fds_end']:<4}{g['threads_after_warmup']:>5}->{g['threads_end']:<4}")  # fmt: skip
    (out / "soak.json").write_text(
        json.dumps({"minutes": result.wall_s / 60, "loops": result.play.loops, "nodes": report}, indent=2)
    )
    # fds and threads may differ by a transient one or two (a timer or writer thread mid-flight).
    ok = result.launcher_exit == 0 and all(
        g.get("rss_growth_pct", 0) < 10
        and g.get("fds_end", 0) <= g.get("fds_after_warmup", 0) + 2
        and g.get("threads_end", 0) <= g.get("threads_after_warmup", 0) + 2
        for g in report.values()
    )
    print(f"soak: {'PASS' if ok else 'FAIL'}; curve {out / 'soak_rss.png'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
