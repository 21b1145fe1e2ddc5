"""Bag write/read throughput (MB/s) on PointCloud2 + Image traffic, for `make bench-sim`.

`bench_bag_io(tmp_dir)` writes a few MB of LiDAR-like clouds (x, y, z, intensity, ring, t) and
mono16 ambient images through `BagWriter` (plain and zstd) and reads them back with
`BagReader`; the baseline is a plain file write/read of the same CDR bytes in the same run, so
the ratios say what the MCAP/rosbag2 layer costs. Messages are serialised with the rosbags
typestore (no rclpy). Standalone: `python -m seafuse_bags.bag_bench [--mb 16] [--out file.json]`.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from seafuse_bags.bagio import BagReader, BagWriter, typestore

CLOUD_TYPE, IMAGE_TYPE = "sensor_msgs/msg/PointCloud2", "sensor_msgs/msg/Image"


def _header(store, stamp_ns: int, frame: str):
    time_cls, header_cls = store.types["builtin_interfaces/msg/Time"], store.types["std_msgs/msg/Header"]
    return header_cls(stamp=time_cls(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id=frame)


def make_traffic(*, target_mb: float, seed: int = 0) -> list[tuple[str, str, int, bytes]]:
    """(topic, type, log_time_ns, cdr) tuples: 10 Hz clouds of 32k points + 128 x 1024 mono16 images."""
    store = typestore()
    rng = np.random.default_rng(seed)
    field_cls, cloud_cls, image_cls = (store.types[t] for t in ("sensor_msgs/msg/PointField", CLOUD_TYPE, IMAGE_TYPE))
    dtype = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4"), ("ring", "<u2"), ("t", "<f4")])
    fields = [field_cls(name=n, offset=dtype.fields[n][1], datatype=7, count=1) for n in dtype.names]
    fields[4] = field_cls(name="ring", offset=dtype.fields["ring"][1], datatype=4, count=1)
    out, stamp, total = [], 1_700_000_000 * 10**9, 0
    while total < target_mb * 1e6:
        points = np.zeros(32_768, dtype=dtype)
        for name in ("x", "y", "z", "intensity", "t"):
            points[name] = rng.normal(size=points.size)  # noise: a worst case for zstd
        points["ring"] = np.arange(points.size) % 128
        cloud = cloud_cls(
            header=_header(store, stamp, "lidar"), height=1, width=points.size, fields=fields, is_bigendian=False,
            point_step=dtype.itemsize, row_step=dtype.itemsize * points.size,
            data=np.frombuffer(points.tobytes(), np.uint8), is_dense=True,
        )  # fmt: skip
        # A smooth image (what an ambient image looks like), which compresses.
        ambient = (np.add.outer(np.arange(128), np.arange(1024)) * 7 % 4096).astype("<u2")
        image = image_cls(
            header=_header(store, stamp, "lidar"), height=128, width=1024, encoding="mono16", is_bigendian=0,
            step=2048, data=np.frombuffer(ambient.tobytes(), np.uint8),
        )  # fmt: skip
        for topic, msgtype, msg in (("/lidar/points", CLOUD_TYPE, cloud), ("/lidar/ambient", IMAGE_TYPE, image)):
            data = bytes(store.serialize_cdr(msg, msgtype))
            out.append((topic, msgtype, stamp, data))
            total += len(data)
        stamp += 100_000_000
    return out


def _time_write(path: Path, traffic, *, compression: bool) -> float:
    start = time.perf_counter()
    with BagWriter(path, compression=compression) as bag:
        for topic, msgtype, stamp, data in traffic:
            bag.write(topic, msgtype, stamp, data)
    return time.perf_counter() - start


def _time_read(path: Path) -> tuple[float, int]:
    start = time.perf_counter()
    with BagReader(path) as reader:
        count = sum(1 for _ in reader.messages())
    return time.perf_counter() - start, count


def _time_plain(path: Path, traffic) -> tuple[float, float]:
    start = time.perf_counter()
    with path.open("wb") as stream:
        for *_, data in traffic:
            stream.write(data)
    written = time.perf_counter() - start
    start = time.perf_counter()
    with path.open("rb") as stream:
        while stream.read(1 << 20):
            pass
    return written, time.perf_counter() - start


def bench_bag_io(tmp_dir: str | Path, *, target_mb: float = 8.0, repeats: int = 3) -> dict:
    """Write/read MB/s of BagWriter/BagReader (plain and zstd) vs plain file I/O (best of `repeats`)."""
    tmp_dir = Path(tmp_dir)
    traffic = make_traffic(target_mb=target_mb)
    payload_mb = sum(len(d) for *_, d in traffic) / 1e6
    best: dict[str, float] = {}

    def keep(key: str, seconds: float) -> None:
        best[key] = min(best.get(key, float("inf")), seconds)

    sizes = {}
    for rep in range(repeats):
        for compression in (False, True):
            name = "zstd" if compression else "plain"
            bag = tmp_dir / f"bench_{name}_{rep}"
            keep(f"{name}_write", _time_write(bag, traffic, compression=compression))
            seconds, count = _time_read(bag)
            keep(f"{name}_read", seconds)
            sizes[name] = sum(p.stat().st_size for p in bag.glob("*.mcap"))
            shutil.rmtree(bag)
        raw = tmp_dir / f"bench_raw_{rep}.bin"
        write_s, read_s = _time_plain(raw, traffic)
        raw.unlink()
        keep("baseline_write", write_s)
        keep("baseline_read", read_s)
    rates = {f"{k}_mb_s": round(payload_mb / v, 1) for k, v in best.items()}
    result = {
        "payload_mb": round(payload_mb, 2),
        "messages": len(traffic),
        "read_count_ok": count == len(traffic),
        "repeats": repeats,
        **rates,
        "zstd_size_ratio": round(sizes["zstd"] / sizes["plain"], 3),
    }
    for mode in ("plain", "zstd"):
        for op in ("write", "read"):
            result[f"{mode}_{op}_vs_baseline"] = round(best[f"baseline_{op}"] / best[f"{mode}_{op}"], 3)
    return result


def format_table(result: dict) -> str:
    lines = [f"bag I/O, {result['payload_mb']} MB of PointCloud2 + Image CDR ({result['messages']} messages)"]
    lines.append(f"{'mode':<10} {'write MB/s':>11} {'x baseline':>11} {'read MB/s':>10} {'x baseline':>11}")
    for mode in ("baseline", "plain", "zstd"):
        w, r = result[f"{mode}_write_mb_s"], result[f"{mode}_read_mb_s"]
        wr = 1.0 if mode == "baseline" else result[f"{mode}_write_vs_baseline"]
        rr = 1.0 if mode == "baseline" else result[f"{mode}_read_vs_baseline"]
        lines.append(f"{mode:<10} {w:>11.1f} {wr:>11.3f} {r:>10.1f} {rr:>11.3f}")
    lines.append(f"zstd file size / plain: {result['zstd_size_ratio']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mb", type=float, default=8.0, help="payload size, MB")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[2] / "out" / "bench_bag_io.json")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        result = bench_bag_io(tmp, target_mb=args.mb, repeats=args.repeats)
    print(format_table(result))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
