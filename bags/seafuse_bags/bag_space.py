"""Disk-space guards for the bag writer, so that a full disk still leaves a closed, readable bag.

Two pieces, used by `seafuse_bags.bagio.BagWriter`:

- `RecordFile` replaces the file object of rosbags' MCAP writer. It buffers writes in memory and
  writes them out only on `flush()`, which the bag writer calls between MCAP records. A flush that
  fails (ENOSPC) truncates the file back to its last complete record and keeps the buffer, so a
  later flush (after space was freed) writes the same bytes at the same offsets: the MCAP writer's
  chunk index stays true.
- `SpaceReserve` holds allocated space in a hidden file next to the MCAP file, at least as large as
  what closing the bag still has to write (the pending chunk, its index and the summary). Before a
  message is accepted the reserve grows to cover it; when it cannot grow the disk is full and the
  message is refused. Closing deletes the reserve first, so the close has that space.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})
"""errno values that mean the file system (or the user's quota) is full."""

RESERVE_STEP_BYTES = 256 * 1024
"""The reserve grows in steps of this many bytes."""

RESERVE_NAME = ".seafuse_space_reserve"
"""Name of the reserve file in the bag directory (removed on close; left behind by a killed writer)."""


def is_disk_full(exc: OSError) -> bool:
    """True when `exc` says that the file system or the quota is full."""
    return exc.errno in DISK_FULL_ERRNOS


class RecordFile:
    """A write-only file that writes whole records or nothing; see the module docstring."""

    def __init__(self, path: Path, offset: int) -> None:
        self.path = path
        self._fd = os.open(path, os.O_WRONLY)
        self._committed = offset
        """Bytes of the file known to be on disk."""
        self._buffer = bytearray()

    @property
    def pending(self) -> int:
        """Bytes written but not yet flushed."""
        return len(self._buffer)

    def write(self, data) -> int:
        self._buffer += data
        return len(data)

    def tell(self) -> int:
        return self._committed + len(self._buffer)

    def flush(self) -> None:
        """Write the buffer at the committed offset; on OSError truncate back and keep it."""
        if not self._buffer:
            return
        view = memoryview(self._buffer)
        written = 0
        try:
            while written < len(view):
                written += os.pwrite(self._fd, view[written:], self._committed + written)
        except OSError:
            os.ftruncate(self._fd, self._committed)
            raise
        finally:
            view.release()
        self._committed += written
        self._buffer.clear()

    def close(self) -> None:
        """Flush and close; the descriptor is closed even when the flush fails."""
        if self._fd < 0:
            return
        try:
            self.flush()
        finally:
            os.close(self._fd)
            self._fd = -1


class SpaceReserve:
    """Allocated space held back for closing a bag; see the module docstring."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / RESERVE_NAME
        self.size = 0
        """Bytes allocated now."""
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)

    def ensure(self, needed: int) -> None:
        """Grow the reserve to at least `needed` bytes; OSError (ENOSPC) when the disk cannot hold it."""
        if needed <= self.size or self._fd < 0:
            return
        size = -(-needed // RESERVE_STEP_BYTES) * RESERVE_STEP_BYTES
        os.posix_fallocate(self._fd, 0, size)
        self.size = size

    def release(self) -> None:
        """Delete the reserve, freeing its space (idempotent)."""
        if self._fd < 0:
            return
        os.close(self._fd)
        self._fd = -1
        self.size = 0
        self.path.unlink(missing_ok=True)
