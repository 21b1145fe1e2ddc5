"""`seafuse bag info`: duration, start/end, topics, types, counts, rates, sizes, compression.

`bag_summary(path)` returns a plain dict (the `--json` output); `format_summary` renders it
as a table. Sizes are per-topic CDR payload bytes, measured by reading every message.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

from seafuse_bags.bagio import BagReader


def _iso(ns: int) -> str:
    return dt.datetime.fromtimestamp(ns / 1e9, tz=dt.UTC).isoformat(timespec="milliseconds")


def _qos_text(qos) -> str:
    if not qos:
        return "unknown"
    names = {f"{q.reliability.name.lower()}/{q.durability.name.lower()}/depth {q.depth}" for q in qos}
    return ", ".join(sorted(names))


def bag_summary(path: str | Path, *, recover: bool = False) -> dict:
    """Summary of a bag as a JSON-ready dict (see the module docstring)."""
    with BagReader(path, recover=recover) as reader:
        per_topic: dict[str, dict] = {
            topic: {
                "type": info.msgtype,
                "count": 0,
                "bytes": 0,
                "first_ns": None,
                "last_ns": None,
                "qos": _qos_text(info.qos),
            }
            for topic, info in reader.topic_info.items()
        }
        for msg in reader.messages():
            entry = per_topic[msg.topic]
            entry["count"] += 1
            entry["bytes"] += len(msg.data)
            entry["first_ns"] = msg.log_time_ns if entry["first_ns"] is None else entry["first_ns"]
            entry["last_ns"] = msg.log_time_ns
        for entry in per_topic.values():
            span = (entry["last_ns"] - entry["first_ns"]) / 1e9 if entry["count"] > 1 else 0.0
            entry["rate_hz"] = round((entry["count"] - 1) / span, 3) if span > 0 else 0.0
        files = [{"path": p.name, "bytes": p.stat().st_size} for p in reader.files]
        return {
            "path": str(reader.path),
            "files": files,
            "file_bytes": sum(f["bytes"] for f in files),
            "compression": reader.compression,
            "duration_s": reader.duration_ns / 1e9,
            "start_ns": reader.start_ns,
            "end_ns": reader.end_ns,
            "start": _iso(reader.start_ns),
            "end": _iso(reader.end_ns),
            "message_count": sum(e["count"] for e in per_topic.values()),
            "recovered": reader.recovered,
            "problems": list(reader.problems),
            "topics": dict(sorted(per_topic.items())),
        }


def format_summary(summary: dict) -> str:
    """Human-readable table of a `bag_summary` dict."""
    lines = [
        f"bag:          {summary['path']}",
        f"files:        {len(summary['files'])} ({summary['file_bytes'] / 1e6:.2f} MB), compression {summary['compression']}",
        f"duration:     {summary['duration_s']:.3f} s",
        f"start / end:  {summary['start']} / {summary['end']}",
        f"messages:     {summary['message_count']}",
    ]
    if summary["recovered"]:
        lines.append("RECOVERED (damaged bag, only the readable part is listed):")
        lines += [f"  {p}" for p in summary["problems"]]
    width = max([len(t) for t in summary["topics"]] + [5])
    lines.append(f"{'topic':<{width}}  {'type':<34} {'count':>7} {'rate Hz':>9} {'MB':>9}  qos")
    for topic, e in summary["topics"].items():
        lines.append(
            f"{topic:<{width}}  {e['type']:<34} {e['count']:>7} {e['rate_hz']:>9.2f} {e['bytes'] / 1e6:>9.3f}  {e['qos']}"
        )
    return "\n".join(lines)
