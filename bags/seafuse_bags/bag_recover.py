"""Salvage the readable part of MCAP files that lack a footer/summary or a metadata.yaml.

A recorder killed with SIGKILL leaves an MCAP file whose completed chunks are on disk but whose
summary section (and the bag's metadata.yaml) was never written; rosbags refuses such a bag.
`scan_mcap` streams the file record by record with the `mcap` library, keeps every schema,
channel and message of the chunks that decode, and stops at the first truncated or corrupt
record, reporting where and how many bytes it skipped.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.interfaces import Qos
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.metadata import parse_qos

# What a damaged record can raise while the mcap library parses or decompresses it.
_DAMAGE = (McapError, EOFError, ValueError, KeyError, OSError, zlib.error, RuntimeError)


@dataclass
class ChannelInfo:
    """A channel recovered from the file's records."""

    topic: str
    msgtype: str
    qos: list[Qos]


@dataclass
class ScanReport:
    """What `scan_mcap` could read from one file, and what it had to skip."""

    path: Path
    size_bytes: int
    messages: int = 0
    readable_bytes: int = 0
    complete: bool = False
    """True when the file ends with a footer and the magic (not truncated)."""
    problem: str = ""
    """Why reading stopped early ('' when the whole file was read)."""
    channels: dict[int, ChannelInfo] = field(default_factory=dict)

    @property
    def skipped_bytes(self) -> int:
        return max(self.size_bytes - self.readable_bytes, 0)

    def describe(self) -> str:
        if not self.problem:
            return f"{self.path.name}: {self.messages} messages, whole file read"
        return (
            f"{self.path.name}: {self.messages} messages readable in the first {self.readable_bytes} of "
            f"{self.size_bytes} bytes; skipped {self.skipped_bytes} bytes ({self.problem})"
        )


def _qos_of(channel: Channel) -> list[Qos]:
    text = channel.metadata.get("offered_qos_profiles", "")
    try:
        return parse_qos(text) if text else []
    except ReaderError:
        return []


def scan_mcap(path: str | Path, *, report: ScanReport | None = None) -> Iterator[tuple[ChannelInfo, int, bytes]]:
    """Yield (channel, log_time_ns, cdr_bytes) for every readable message of one MCAP file.

    Messages come in file order (for a recorder that is receive order). Pass a `ScanReport` to
    learn what was read and skipped; the generator itself never raises on damaged data.
    """
    path = Path(path)
    report = report if report is not None else ScanReport(path, 0)
    report.path, report.size_bytes = path, path.stat().st_size
    schemas: dict[int, str] = {}
    with path.open("rb") as stream:
        reader = StreamReader(stream, validate_crcs=True, record_size_limit=1 << 31)
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                report.complete = True
                report.readable_bytes = report.size_bytes
                return
            except _DAMAGE as exc:
                report.problem = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
                if report.problem == "EndOfFile":
                    report.problem = "file truncated: no footer/summary"
                return
            if isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                info = ChannelInfo(record.topic, schemas.get(record.schema_id, ""), _qos_of(record))
                report.channels[record.id] = info
            elif isinstance(record, Message):
                channel = report.channels.get(record.channel_id)
                if channel is None:
                    continue  # a message without its channel cannot be typed
                report.messages += 1
                yield channel, int(record.log_time), bytes(record.data)
            # Chunk contents are yielded as a whole, so everything up to here is intact.
            report.readable_bytes = stream.tell()


def find_mcap_files(bag_dir: Path) -> list[Path]:
    """MCAP files of a bag directory, including split parts still in their own sub-folder."""
    return sorted(bag_dir.rglob("*.mcap"))
