"""`make bench-suite`: real-time replay of the harbor bag through the suite on 2 cores.

Three runs in the same harness: the baseline (detector + matcher + ICP), the same with the
reconstruction trainer training continuously beside them at normal priority (nice 0), and with
the trainer at the suites' setting (`nice: 10`, docs/launch.md). For each: real-time factor of
the replay, per-node processing latency p50/p95 (from the nodes' /diagnostics), dropped inputs
(1 - accepted / sent on each node's primary input), mean CPU and peak RSS per node process.
Ratios compare each trainer run with the baseline (does the trainer starve the real-time nodes?).
Each node row also gives the age of the newest processed input (its output's "age_ms", publish
time minus the input stamp, from /diagnostics).

`--hog N` adds the starved-CPU run "hog": the real-time nodes beside N busy processes at nice 0
(bench_hog.py), judged against the baseline of the same invocation (p95 within 3x, the output age
within what a bounded input queue allows); the table and the JSON ("starved_cpu") say pass/fail.

    python -m seafuse_bags.ros.bench_suite [--bag bags/data/harbor] [--rate 1.0] [--loops 3] [--out out/bench_suite.json]
                                           [--set detector.threads=1 ...] [--runs baseline,trainer_suite] [--hog 2]

`--set LABEL.PARAM=VALUE` overrides a node parameter in every run (VALUE parsed as YAML), to
compare a setting against the committed one with two invocations. PARAM is a declared ROS parameter of the
node (docs/parameters.md); an algorithm field of a node with a profile goes in a profile YAML
(`--set icp.profile=FILE.yaml`).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml
from rclpy.qos import qos_profile_sensor_data

from seafuse_bags.rig import configure_for_rig
from seafuse_bags.ros.bench_hog import BusyProcesses, format_verdict, starvation_verdict
from seafuse_bags.ros.replay import replay_through_suite
from seafuse_ros.launcher import load_suite

ROOT = Path(os.environ.get("SEAFUSE_ROOT", Path(__file__).resolve().parents[3]))
# label -> (node name, primary input topic)
NODES = {
    "detector": ("bev_detector", "/radar/points"),
    "matcher": ("cross_modal_matcher", "/camera/image_raw"),
    "icp": ("icp_aligner", "/lidar/points"),
    "recon": ("recon_trainer", "/camera/image_raw"),
}
# label -> output whose "age_ms" is the age of the newest processed input
AGE_OF = {"detector": "/detector/boxes", "matcher": "/matcher/homography", "icp": "/icp/odom", "recon": "/recon/status"}
REALTIME = ["detector", "matcher", "icp"]
TARGETS = {"dropped_pct": 5.0, "detector_p95_ms": 150.0, "icp_p95_ms": 100.0}
# run name -> (nodes, trainer niceness: None = the suite file's)
RUNS = {
    "baseline": (REALTIME, None),
    "trainer_nice0": ([*REALTIME, "recon"], 0),
    "trainer_suite": ([*REALTIME, "recon"], None),
    # The trainer by itself on a keyframe stream (issue 4: "a 2 Hz keyframe stream is kept up
    # with"): `make bench-stream` plays tidal_flat's 3 Hz camera at rate 2/3.
    "trainer_alone": (["recon"], None),
    # The real-time nodes beside --hog busy processes at nice 0 (bench_hog.py).
    "hog": (REALTIME, None),
}
DEFAULT_HOG = 2
"""Busy processes of the "hog" run when --runs names it without --hog."""


def _node_row(label: str, result) -> dict:
    name, topic = NODES[label]
    diag = next((v for k, v in result.monitor.diagnostics.items() if k.endswith("/" + name)), {})
    sent = result.play.per_topic.get(topic, 0)
    accepted = int(diag.get(f"in {topic} accepted", 0))
    samples = result.monitor.samples.get(label, [])
    # Nodes that pair inputs time their core call as "inference"; the others time each input.
    key = "time inference ms" if "time inference ms.p95" in diag else f"in {topic} latency_ms"
    age = f"out {AGE_OF[label]} age_ms"
    return {
        "latency_of": key,
        "p50_ms": float(diag.get(f"{key}.p50", "nan")),
        "p95_ms": float(diag.get(f"{key}.p95", "nan")),
        "sent": sent,
        "accepted": accepted,
        "dropped_pct": 100.0 * (1.0 - accepted / sent) if sent else float("nan"),
        "age_p50_ms": float(diag.get(f"{age}.p50", "nan")),
        "age_p95_ms": float(diag.get(f"{age}.p95", "nan")),
        "age_max_ms": float(diag.get(f"{age}.max", "nan")),
        "cpu_pct_mean": float(np.mean([s.cpu_pct for s in samples[1:]])) if len(samples) > 1 else float("nan"),
        "rss_mb_peak": max((s.rss_mb for s in samples), default=float("nan")),
    }


def parse_overrides(items: list[str]) -> dict[str, dict[str, object]]:
    """["detector.threads=1", ...] -> {"detector": {"threads": 1}} (values parsed as YAML)."""
    out: dict[str, dict[str, object]] = {}
    for item in items:
        key, sep, value = item.partition("=")
        label, dot, param = key.partition(".")
        if not sep or not dot or label not in NODES or not param:
            raise SystemExit(f"--set expects LABEL.PARAM=VALUE with LABEL in {sorted(NODES)}, got {item!r}")
        out.setdefault(label, {})[param] = yaml.safe_load(value)
    return out


def run_once(
    bag: Path,
    labels: list[str],
    rate: float,
    work: Path,
    *,
    recon_nice: int | None = None,
    loops: int = 1,
    overrides: dict[str, dict[str, object]] | None = None,
    hog: int = 0,
) -> dict:
    suite = load_suite(ROOT / "ros_ws" / "config" / "suite_demo.yaml").select(labels)
    configure_for_rig(suite, bag)
    for spec in suite.nodes:
        spec.parameters.update((overrides or {}).get(spec.label, {}))
        if spec.label == "recon":
            spec.parameters["steps_per_keyframe"] = 0  # continuous worker-thread training, as onboard
            spec.nice = spec.nice if recon_nice is None else recon_nice
    name = (
        "out_" + "_".join(labels) + ("" if recon_nice is None else f"_nice{recon_nice}") + (f"_hog{hog}" if hog else "")
    )
    with BusyProcesses(hog) as busy:
        result = replay_through_suite(
            bag,
            suite,
            work / name,
            record_regex=r"^/(detector|matcher|icp|recon)/",
            lockstep=False,
            rate=rate,
            loop=loops > 1,
            max_loops=loops,
        )
    # Real-time factor of the playing itself: node start-up and DDS discovery are not replay time.
    play = result.play
    rtf = play.loops * play.bag_span_s / play.play_s if play.play_s else float("nan")
    return {
        "rtf": rtf,
        "wall_s": play.wall_s,
        "play_s": play.play_s,
        "hog": {"processes": hog, "nice": busy.nice},
        # Seconds between two inputs of each node's primary topic, in bag time.
        "periods_s": {
            label: play.loops * play.bag_span_s / n for label in labels if (n := play.per_topic.get(NODES[label][1], 0))
        },
        "nodes": {label: _node_row(label, result) for label in labels},
    }


def _chosen_runs(runs: str | None, hog: int | None) -> tuple[list[str], int]:
    """(run names, busy processes of the hog run) from --runs and --hog (module doc)."""
    if runs is None:
        chosen = ["baseline", "hog"] if hog else [r for r in RUNS if r != "hog"]
    else:
        chosen = [r for r in runs.split(",") if r]
    needs_baseline = set(chosen) - {"baseline", "trainer_alone"}
    if not chosen or not set(chosen) <= set(RUNS) or (needs_baseline and "baseline" not in chosen):
        raise SystemExit(
            f"--runs: a subset of {', '.join(RUNS)}; the trainer_nice*, trainer_suite and hog runs need baseline"
        )
    if hog is not None and hog < 1:
        raise SystemExit("--hog: at least 1 busy process")
    return chosen, (hog or DEFAULT_HOG) if "hog" in chosen else 0


def _print_tables(runs: dict, ratios: dict, verdict: dict, hog: int) -> None:
    print(
        f"{'run':<15}{'node':<10}{'p50 ms':>9}{'p95 ms':>9}{'sent':>6}{'acc':>6}{'drop %':>8}"
        f"{'age p50':>9}{'age p95':>9}{'age max':>9}{'CPU %':>8}{'RSS MB':>9}"
    )
    for run_name, run in runs.items():
        for label, row in run["nodes"].items():
            print(f"{run_name:<15}{label:<10}{row['p50_ms']:>9.1f}{row['p95_ms']:>9.1f}{row['sent']:>6}{row['accepted']:>6}"
                  f"{row['dropped_pct']:>8.1f}{row['age_p50_ms']:>9.0f}{row['age_p95_ms']:>9.0f}{row['age_max_ms']:>9.0f}"
                  f"{row['cpu_pct_mean']:>8.0f}{row['rss_mb_peak']:>9.0f}")  # fmt: skip
    if ratios:
        print("p95 / baseline: " + ", ".join(f"{k} {v:.2f}" for k, v in ratios.items()))
    if verdict:
        print("\n".join(format_verdict(verdict, hog)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bag", default=str(ROOT / "bags" / "data" / "harbor"))
    parser.add_argument("--rate", type=float, default=1.0)
    # One pass of a shipped bag is 40 inputs per node: a p95 of 40 samples is its second-largest.
    parser.add_argument("--loops", type=int, default=3, help="passes over the bag per run (more latency samples)")
    parser.add_argument("--out", default=str(ROOT / "out" / "bench_suite.json"))
    parser.add_argument("--set", action="append", default=[], metavar="LABEL.PARAM=VALUE", help="node parameter")
    parser.add_argument("--runs", default=None, help=f"comma-separated subset of {','.join(RUNS)}")
    parser.add_argument("--hog", type=int, default=None, help="busy processes of the hog run (alone: baseline,hog)")
    args = parser.parse_args(argv)
    overrides = parse_overrides(args.set)
    chosen, hog = _chosen_runs(args.runs, args.hog)
    work, bag = Path(tempfile.mkdtemp(prefix="seafuse_bench_suite_")), Path(args.bag)
    runs = {}
    try:
        for name, (labels, nice) in RUNS.items():
            if name in chosen:
                hog_n = hog if name == "hog" else 0
                runs[name] = run_once(bag, labels, args.rate, work, recon_nice=nice, loops=args.loops,
                                      overrides=overrides, hog=hog_n)  # fmt: skip
    finally:
        shutil.rmtree(work, ignore_errors=True)
    base = runs["baseline"]["nodes"] if "baseline" in runs else {}
    ratios = {
        f"{run_name}.{n}_p95_ratio": runs[run_name]["nodes"][n]["p95_ms"] / base[n]["p95_ms"]
        for run_name in runs
        if run_name != "baseline"
        for n in base
        if n in runs[run_name]["nodes"]
        if base[n]["p95_ms"] > 0
    }
    verdict = {}
    if "hog" in runs:
        periods = runs["hog"]["periods_s"]
        verdict = starvation_verdict(base, runs["hog"]["nodes"], periods, qos_profile_sensor_data.depth)
    print(
        f"bag {args.bag} at rate {args.rate}; real-time factor "
        + ", ".join(f"{k} {v['rtf']:.2f}" for k, v in runs.items())
    )
    _print_tables(runs, ratios, verdict, hog)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    report = {"runs": runs, "ratios": ratios, "targets": TARGETS, "overrides": overrides}
    if verdict:
        passed = all(v["p95_pass"] and v["age_pass"] for v in verdict.values())
        report["starved_cpu"] = {"busy_processes": hog, "pass": passed, "nodes": verdict}
        print(f"starved CPU: {'pass' if passed else 'FAIL'}")
    Path(args.out).write_text(json.dumps(report, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
