"""rosbag2 (MCAP storage) reading and writing on `rosbags`, with SeaFuse's custom types.

Messages travel as CDR bytes: the recorder gets them raw from DDS, the simulator serialises them
with rclpy (see `seafuse_bags.ros.messages`), the player publishes them raw. The typestore holds
every ROS 2 Jazzy standard type plus `seafuse_msgs`, so the MCAP schemas carry full message
definitions and any reader (the `mcap` library with `mcap-ros2-support`, Foxglove) decodes them.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


class BagError(RuntimeError):
    """A bag cannot be read or written; the message names the file and the reason."""


def _seafuse_msg_dirs() -> list[Path]:
    dirs = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "share" / "seafuse_msgs" / "msg"
        if candidate.is_dir():
            dirs.append(candidate)
    source = Path(__file__).resolve().parents[2] / "msgs" / "msg"
    if source.is_dir():
        dirs.append(source)
    return dirs


@functools.cache
def typestore():
    """ROS 2 Jazzy typestore with the seafuse_msgs types registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    dirs = _seafuse_msg_dirs()
    if not dirs:
        raise BagError("seafuse_msgs .msg files not found (build the workspace: make setup)")
    types = {}
    for path in sorted(dirs[0].glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"seafuse_msgs/msg/{path.stem}"))
    store.register(types)
    return store


@dataclass(frozen=True)
class BagMessage:
    """One message of a bag: topic, type name, receive time (ns) and CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


class BagWriter:
    """Write a rosbag2 directory with MCAP storage and metadata.yaml.

    Use as a context manager; topics are added on first write or explicitly with `add_topic`.
    """

    def __init__(self, path: str | Path, *, compression: bool = False) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path} already exists; refusing to overwrite a bag")
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if compression:
            # STORAGE = zstd chunk compression inside the MCAP file, which every MCAP reader
            # understands (rosbag2 per-message compression is not part of the MCAP format).
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._connections: dict[str, object] = {}
        self._opened = False

    def __enter__(self) -> BagWriter:
        self._writer.open()
        self._opened = True
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._opened:
            self._writer.close()
            self._opened = False

    def add_topic(self, topic: str, msgtype: str, *, qos: Sequence = ()) -> None:
        """Register a topic with its type (e.g. 'sensor_msgs/msg/Image')."""
        if topic in self._connections:
            return
        store = typestore()
        if msgtype not in store.fielddefs:
            raise BagError(f"unknown message type {msgtype!r} for topic {topic}")
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=store, offered_qos_profiles=qos
        )

    def write(self, topic: str, msgtype: str, log_time_ns: int, data: bytes) -> None:
        """Append one CDR-serialised message received at log_time_ns."""
        self.add_topic(topic, msgtype)
        self._writer.write(self._connections[topic], int(log_time_ns), data)


class BagReader:
    """Read a rosbag2 directory (MCAP or SQLite3 storage) as raw BagMessages in time order."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except Exception as exc:  # rosbags raises several types; report them as one
            raise BagError(f"cannot open bag {self.path}: {exc}") from exc

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._reader.close()

    @property
    def topics(self) -> dict[str, str]:
        """{topic: message type}."""
        return {c.topic: c.msgtype for c in self._reader.connections}

    @property
    def duration_ns(self) -> int:
        return int(self._reader.duration)

    @property
    def message_count(self) -> int:
        return int(self._reader.message_count)

    def messages(self, topics: Sequence[str] | None = None) -> Iterator[BagMessage]:
        """Iterate messages (all topics or the given ones) in log-time order."""
        conns = [c for c in self._reader.connections if topics is None or c.topic in topics]
        try:
            for conn, log_time, data in self._reader.messages(connections=conns):
                yield BagMessage(conn.topic, conn.msgtype, int(log_time), bytes(data))
        except Exception as exc:
            raise BagError(f"error reading {self.path}: {exc}") from exc
