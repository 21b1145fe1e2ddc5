"""rosbag2 (MCAP storage) reading and writing on `rosbags`, with SeaFuse's custom types.

Messages travel as CDR bytes: the recorder gets them raw from DDS, the simulator serialises them
with rclpy (see `seafuse_bags.ros.messages`), the player publishes them raw. The typestore holds
every ROS 2 Jazzy standard type plus `seafuse_msgs`, so the MCAP schemas carry full message
definitions and any reader (the `mcap` library with `mcap-ros2-support`, Foxglove) decodes them.

API (stable; other packages use it):

- `BagWriter(path, *, compression=False, max_size_bytes=None, max_duration_ns=None)`: context
  manager; `.add_topic(topic, msgtype, qos=[rosbags Qos...])`, `.write(topic, msgtype,
  log_time_ns, data)`. With a size/duration limit the bag is split into several MCAP files
  (`<name>_0.mcap`, `<name>_1.mcap`...) listed in one metadata.yaml; the part being written lives
  in its own sub-folder until it is complete, so a killed writer leaves whole earlier parts.
  `compression=True` is MCAP chunk (storage) zstd compression, readable by any MCAP reader.
  On a full disk `.write` raises `BagDiskFullError` (the message is not written) and so does every later
  write; `.close()` then still closes the bag with every message written before (`bag_space`).
- `BagReader(path, *, recover=False)`: `.topics {topic: type}`, `.topic_info {topic: TopicInfo}`,
  `.start_ns .end_ns .duration_ns .message_count .compression .files`, `.messages(topics=None)`
  yielding `BagMessage(topic, msgtype, log_time_ns, data)` in log-time order. A truncated or
  corrupt bag raises `BagError` naming the file and what is readable; `recover=True` reads the
  readable part instead (files without footer/summary, bags without metadata.yaml) and lists what
  it skipped in `.problems`.
- `header_stamp_ns(msgtype, data)`: the std_msgs/Header stamp of a CDR message (None if the type
  has no header), without deserialising it.
"""

from __future__ import annotations

import functools
import heapq
import os
import shutil
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Nodetype

from seafuse_bags.bag_recover import ScanReport, find_mcap_files, scan_mcap
from seafuse_bags.bag_space import RecordFile, SpaceReserve, is_disk_full


class BagError(RuntimeError):
    """A bag cannot be read or written; the message names the file and the reason."""


class BagDiskFullError(BagError):
    """The disk holding the bag is full; close() keeps every message written."""

    def __init__(self, message: str, *, written: bool = False) -> None:
        super().__init__(message)
        self.written = written
        """Whether the message whose write raised this is in the bag (its chunk is kept for close)."""


REGISTERED_PACKAGES = {"seafuse_msgs": "msgs/msg", "vision_msgs": "ros_ws/vendor/vision_msgs/msg"}
"""Interface packages added to the Jazzy typestore: package -> its .msg folder in this repository (used
when the ROS installation does not list the package)."""


def _msg_dir(package: str, fallback: str) -> Path | None:
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "share" / package / "msg"
        if candidate.is_dir() and any(candidate.glob("*.msg")):
            return candidate
    source = Path(__file__).resolve().parents[2] / fallback
    return source if source.is_dir() else None


@functools.cache
def typestore():
    """ROS 2 Jazzy typestore with the seafuse_msgs and vision_msgs types registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for package, fallback in REGISTERED_PACKAGES.items():
        folder = _msg_dir(package, fallback)
        if folder is None:
            raise BagError(f"{package} .msg files not found (build the workspace: make setup)")
        for path in sorted(folder.glob("*.msg")):
            types.update(get_types_from_msg(path.read_text(), f"{package}/msg/{path.stem}"))
    store.register(types)
    return store


@functools.cache
def _has_header(msgtype: str) -> bool:
    fields = typestore().fielddefs.get(msgtype, ((), ()))[1]
    return bool(fields) and fields[0][1] == (Nodetype.NAME, "std_msgs/msg/Header")


def header_stamp_ns(msgtype: str, data: bytes) -> int | None:
    """Header stamp (ns) of a CDR message whose first field is a std_msgs/Header, else None.

    CDR layout: 4-byte encapsulation header (byte 1: 0 big endian, 1 little endian), then the
    stamp as int32 sec + uint32 nanosec; reading 8 bytes avoids a full deserialisation.
    """
    if not _has_header(msgtype) or len(data) < 12:
        return None
    order = "<" if data[1] & 1 else ">"
    sec, nanosec = struct.unpack_from(order + "iI", data, 4)
    return sec * 1_000_000_000 + nanosec


@dataclass(frozen=True)
class BagMessage:
    """One message of a bag: topic, type name, receive time (ns) and CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


@dataclass
class TopicInfo:
    """A topic of a bag: type, message count and the QoS profiles its publishers offered."""

    msgtype: str
    count: int = 0
    qos: list = field(default_factory=list)
    """rosbags.interfaces.Qos profiles as recorded (empty when unknown)."""


class BagWriter:
    """Write a rosbag2 directory with MCAP storage and metadata.yaml, optionally split.

    Use as a context manager; topics are added on first write or explicitly with `add_topic`.
    Splitting: a new MCAP file starts when the current one holds `max_size_bytes` of message data
    (uncompressed CDR) or spans `max_duration_ns` of log time.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        compression: bool = False,
        max_size_bytes: int | None = None,
        max_duration_ns: int | None = None,
    ) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path} already exists; refusing to overwrite a bag")
        self.compression = compression
        self.max_size_bytes = max_size_bytes
        self.max_duration_ns = max_duration_ns
        self.split = bool(max_size_bytes or max_duration_ns)
        self._topics: dict[str, tuple[str, list]] = {}
        self._writer: Writer | None = None
        self._connections: dict[str, object] = {}
        self._parts: list[dict] = []  # metadata of finished parts (split mode)
        self._part_bytes = 0
        self._part_start_ns: int | None = None
        self._opened = False
        self._reserve: SpaceReserve | None = None
        self.disk_full: BagDiskFullError | None = None
        """The first disk-full error; every write after it is refused."""

    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def open(self) -> None:
        if self.split:
            self.path.mkdir(parents=True)
        self._opened = True
        self._start_part()

    def _start_part(self) -> None:
        target = self.path / f"{self.path.name}_{len(self._parts)}" if self.split else self.path
        self._writer = Writer(target, version=9, storage_plugin=StoragePlugin.MCAP)
        if self.compression:
            # STORAGE = zstd chunk compression inside the MCAP file, which every MCAP reader
            # understands (rosbag2 per-message compression is not part of the MCAP format).
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        storage = self._writer.storage
        storage.bio.close()  # holds only the MCAP header so far
        storage.bio = RecordFile(storage.path, storage.path.stat().st_size)
        self._reserve = SpaceReserve(self.path)
        self._connections = {}
        self._part_bytes, self._part_start_ns = 0, None
        for topic, (msgtype, qos) in self._topics.items():
            self._connect(topic, msgtype, qos)

    def _finish_part(self) -> None:
        self._reserve.release()  # its space is what the close below writes into
        try:
            self._writer.close()
        except OSError as exc:
            raise BagError(
                f"cannot close {self._writer.path}: {exc}; open it with recover=True for the readable part"
            ) from exc
        if not self.split:
            return
        part_dir = self._writer.path
        meta = yaml.safe_load((part_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        for name in meta["relative_file_paths"]:
            (part_dir / name).rename(self.path / name)
        shutil.rmtree(part_dir)
        self._parts.append(meta)

    def close(self) -> None:
        if not self._opened:
            return
        self._opened = False
        self._finish_part()
        if self.split:
            merged = _merge_metadata(self._parts)
            (self.path / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": merged}))

    def flush(self) -> None:
        """Push completed chunks to the OS so that a killed process leaves them readable."""
        storage = getattr(self._writer, "storage", None)
        if storage is None or self.disk_full is not None:
            return
        try:
            storage.bio.flush()
        except OSError as exc:
            self._raise_disk_full(exc, "writing a chunk", written=True)

    def _raise_disk_full(self, exc: OSError, doing: str, *, written: bool = False) -> None:
        if not is_disk_full(exc):
            raise BagError(f"{self._writer.path}: {doing}: {exc}") from exc
        text = f"disk full at {self.path} ({doing}): {exc.strerror}"
        self.disk_full = BagDiskFullError(text)
        raise BagDiskFullError(text, written=written) from exc

    def _reserve_for(self, size: int) -> None:
        """Grow the reserve to cover closing the bag with a `size`-byte message more."""
        storage = self._writer.storage
        summary = 64 * 1024 + 128 * len(storage.chunks) + 8 * 1024 * len(self._topics)
        try:
            self._reserve.ensure(storage.bio.pending + storage.chunk.bio.tell() + size + summary)
        except OSError as exc:
            self._raise_disk_full(exc, "reserving space to close the bag")

    def _connect(self, topic: str, msgtype: str, qos: list) -> None:
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=typestore(), offered_qos_profiles=qos
        )

    def add_topic(self, topic: str, msgtype: str, *, qos: Sequence = ()) -> None:
        """Register a topic with its type (e.g. 'sensor_msgs/msg/Image') and offered QoS."""
        if topic in self._topics:
            return
        if msgtype not in typestore().fielddefs:
            raise BagError(f"unknown message type {msgtype!r} for topic {topic}")
        self._topics[topic] = (msgtype, list(qos))
        self._connect(topic, msgtype, list(qos))

    def write(self, topic: str, msgtype: str, log_time_ns: int, data: bytes) -> None:
        """Append one CDR-serialised message received at log_time_ns (BagDiskFullError: not written)."""
        if self.disk_full is not None:
            raise self.disk_full
        log_time_ns = int(log_time_ns)
        if self.split and self._part_start_ns is not None and self._part_full(log_time_ns, len(data)):
            self._finish_part()
            self._start_part()
        self.add_topic(topic, msgtype)
        self._reserve_for(len(data))
        self._writer.write(self._connections[topic], log_time_ns, data)
        if self._writer.storage.bio.pending:  # a chunk was completed: write it out now
            self.flush()
        self._part_bytes += len(data)
        if self._part_start_ns is None:
            self._part_start_ns = log_time_ns

    def _part_full(self, log_time_ns: int, size: int) -> bool:
        if self.max_size_bytes and self._part_bytes + size > self.max_size_bytes:
            return True
        return bool(self.max_duration_ns and log_time_ns - self._part_start_ns >= self.max_duration_ns)


def _merge_metadata(parts: list[dict]) -> dict:
    """One rosbag2 metadata dict listing every part's file, with summed counts."""
    merged = dict(parts[0])
    starts = [p["starting_time"]["nanoseconds_since_epoch"] for p in parts if p["message_count"]]
    ends = [
        p["starting_time"]["nanoseconds_since_epoch"] + p["duration"]["nanoseconds"]
        for p in parts
        if p["message_count"]
    ]
    merged["starting_time"] = {"nanoseconds_since_epoch": min(starts) if starts else 0}
    merged["duration"] = {"nanoseconds": (max(ends) - min(starts)) if starts else 0}
    merged["message_count"] = sum(p["message_count"] for p in parts)
    merged["relative_file_paths"] = [name for p in parts for name in p["relative_file_paths"]]
    merged["files"] = [f for p in parts for f in p.get("files", [])]
    topics: dict[str, dict] = {}
    for part in parts:
        for entry in part["topics_with_message_count"]:
            name = entry["topic_metadata"]["name"]
            if name in topics:
                topics[name]["message_count"] += entry["message_count"]
            else:
                topics[name] = {"topic_metadata": entry["topic_metadata"], "message_count": entry["message_count"]}
    merged["topics_with_message_count"] = list(topics.values())
    return merged


class BagReader:
    """Read a rosbag2 directory (MCAP or SQLite3 storage) as raw BagMessages in time order.

    `path` is a bag directory or a single .mcap file. With `recover=True`, files lacking a
    footer/summary and directories lacking metadata.yaml are read up to the first damaged
    record; `.problems` then lists what was skipped (empty for an intact bag).
    """

    def __init__(self, path: str | Path, *, recover: bool = False) -> None:
        self.path = Path(path)
        self.recover = recover
        self.recovered = False
        self.problems: list[str] = []
        self._reader: Reader | None = None
        self._info: dict[str, TopicInfo] = {}
        self._times = (0, 0)
        self._count = 0
        if not self.path.exists():
            raise BagError(f"bag {self.path} does not exist")
        if self.path.is_dir() and (self.path / "metadata.yaml").is_file():
            try:
                self._open_rosbags()
                return
            except Exception as exc:  # rosbags raises several types; report them as one
                reason = f"{type(exc).__name__}: {exc}"
        else:
            reason = "not a rosbag2 directory with metadata.yaml" if self.path.is_dir() else "a bare MCAP file"
        self._open_recovery(reason)

    # -- opening -----------------------------------------------------------------------------
    def _open_rosbags(self) -> None:
        reader = Reader(self.path)
        reader.open()
        self._reader = reader
        self._count = int(reader.message_count)
        self._times = (int(reader.start_time), int(reader.end_time)) if self._count else (0, 0)
        for conn in reader.connections:
            info = self._info.setdefault(conn.topic, TopicInfo(conn.msgtype))
            info.count += int(conn.msgcount)
            info.qos = info.qos or list(conn.ext.offered_qos_profiles)

    def _open_recovery(self, reason: str) -> None:
        files = [self.path] if self.path.is_file() else find_mcap_files(self.path)
        if not files:
            raise BagError(f"cannot open bag {self.path}: {reason}; no .mcap files found")
        self._files = files
        reports = self._scan_all()
        damaged = [r for r in reports if r.problem]
        if (damaged or self.path.is_dir()) and not self.recover:
            readable = "; ".join(r.describe() for r in reports)
            raise BagError(
                f"cannot open bag {self.path}: {reason}. Readable: {readable}. "
                "Open it with recover=True (seafuse bag info/play --recover) to use the readable part."
            )
        self.recovered = True
        self.problems = (
            [reason] + [r.describe() for r in damaged] if self.path.is_dir() else [r.describe() for r in damaged]
        )

    def _scan_all(self) -> list[ScanReport]:
        reports, first, last = [], None, None
        for path in self._files:
            report = ScanReport(path, 0)
            for channel, log_time, _data in scan_mcap(path, report=report):
                info = self._info.setdefault(channel.topic, TopicInfo(channel.msgtype, qos=channel.qos))
                info.count += 1
                first = log_time if first is None else min(first, log_time)
                last = log_time if last is None else max(last, log_time)
            reports.append(report)
        self._count = sum(r.messages for r in reports)
        self._times = (first, last + 1) if first is not None else (0, 0)
        return reports

    # -- context -------------------------------------------------------------------------------
    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    # -- summary -------------------------------------------------------------------------------
    @property
    def topics(self) -> dict[str, str]:
        """{topic: message type}."""
        return {topic: info.msgtype for topic, info in self._info.items()}

    @property
    def topic_info(self) -> dict[str, TopicInfo]:
        """{topic: TopicInfo} with counts and recorded QoS."""
        return dict(self._info)

    @property
    def start_ns(self) -> int:
        return self._times[0]

    @property
    def end_ns(self) -> int:
        return self._times[1]

    @property
    def duration_ns(self) -> int:
        return self._times[1] - self._times[0]

    @property
    def message_count(self) -> int:
        return self._count

    @property
    def compression(self) -> str:
        """Chunk compression of the MCAP files ('zstd', 'none', 'zstd, none' when mixed)."""
        found = set()
        for path in self.files:
            if path.suffix == ".mcap":
                found.update(_chunk_compressions(path))
        return ", ".join(sorted(c or "none" for c in found)) or "none"

    @property
    def files(self) -> list[Path]:
        if self._reader is not None:
            return sorted(p for p in self.path.iterdir() if p.suffix in (".mcap", ".db3"))
        return list(self._files)

    # -- messages ------------------------------------------------------------------------------
    def messages(self, topics: Sequence[str] | None = None) -> Iterator[BagMessage]:
        """Iterate messages (all topics or the given ones) in log-time order."""
        if self._reader is None:
            yield from self._recovered_messages(topics)
            return
        conns = [c for c in self._reader.connections if topics is None or c.topic in topics]
        count = 0
        try:
            for conn, log_time, data in self._reader.messages(connections=conns):
                yield BagMessage(conn.topic, conn.msgtype, int(log_time), bytes(data))
                count += 1
        except Exception as exc:  # rosbags raises several types for damaged chunks
            damage = f"damaged data in {self.path} after {count} readable messages: {type(exc).__name__}: {exc}"
            if self.recover:
                self.recovered = True
                self.problems.append(damage + "; the rest of the bag was skipped")
                return
            raise BagError(
                f"{damage}; open it with recover=True (seafuse bag info/play --recover) to use the readable part"
            ) from exc

    def _recovered_messages(self, topics: Sequence[str] | None) -> Iterator[BagMessage]:
        def one(path: Path) -> Iterator[BagMessage]:
            for channel, log_time, data in scan_mcap(path):
                if topics is None or channel.topic in topics:
                    yield BagMessage(channel.topic, channel.msgtype, log_time, data)

        yield from heapq.merge(*(one(p) for p in self._files), key=lambda m: m.log_time_ns)


def _chunk_compressions(path: Path) -> set[str]:
    """Compression names of the chunks listed in an MCAP summary (empty when it has none)."""
    try:
        with path.open("rb") as stream:
            summary = make_reader(stream).get_summary()
    except (McapError, OSError, ValueError, struct.error):
        return set()
    return {c.compression for c in summary.chunk_indexes} if summary is not None else set()
