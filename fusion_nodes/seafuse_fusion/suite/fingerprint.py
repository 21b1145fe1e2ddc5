"""Content hashes of recorded output messages, for "two replays give identical outputs".

Raw CDR bytes are not comparable (rclpy leaves alignment padding uninitialised), so messages are
decoded and hashed field by field. Fields that measure the machine rather than the data (wall
runtimes, throughput, memory) are left out, as are topics published on wall-clock timers.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from seafuse_bags.bagio import BagReader, typestore

VOLATILE_FIELDS = {"runtime_s", "rays_per_second", "rss_bytes", "buffer_bytes"}


def _feed(h, value) -> None:
    if isinstance(value, np.ndarray):
        h.update(str(value.dtype).encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, (list, tuple)):
        h.update(f"[{len(value)}".encode())
        for item in value:
            _feed(h, item)
    elif hasattr(value, "__dataclass_fields__"):
        for name in value.__dataclass_fields__:
            if name not in VOLATILE_FIELDS:
                h.update(name.encode())
                _feed(h, getattr(value, name))
    else:
        h.update(repr(value).encode())


def message_hash(msg) -> str:
    h = hashlib.sha256()
    _feed(h, msg)
    return h.hexdigest()


def bag_fingerprint(bag_dir: str | Path, *, exclude_prefixes: tuple[str, ...] = ()) -> dict[str, list[str]]:
    """{topic: [hash of each message in order]} of a recorded bag."""
    store = typestore()
    out: dict[str, list[str]] = {}
    with BagReader(bag_dir) as reader:
        topics = [t for t in reader.topics if not t.startswith(exclude_prefixes)]
        for m in reader.messages(topics):
            out.setdefault(m.topic, []).append(message_hash(store.deserialize_cdr(m.data, m.msgtype)))
    return out
