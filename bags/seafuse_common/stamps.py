"""Stamp checks and stamp association shared by every node (no ROS imports).

`StampedBuffer` looks up the item nearest a stamp (poses, camera infos, priors); `StampPairer` pairs
two streams by stamp (camera + radar, camera + ambient image).

Rules, in order, for a message stamp compared with the previous one on the same topic:
- more than `max_future_s` ahead of the node clock          -> reject "stamp_in_future"
- equal to the previous stamp                               -> reject "duplicate_stamp"
- earlier by less than `time_jump_reset_s`                  -> reject "stamp_backwards" (out of order)
- earlier by `time_jump_reset_s` or more                    -> RESET: a looped replay or a restarted
  source; the node clears its buffers/maps and accepts the message as a new start.
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

NS = 1_000_000_000


class StampVerdict(enum.Enum):
    OK = "ok"
    RESET = "reset"
    FUTURE = "stamp_in_future"
    DUPLICATE = "duplicate_stamp"
    BACKWARDS = "stamp_backwards"


@dataclass
class StampGuard:
    """Remembers the last accepted stamp of one topic and classifies the next one."""

    time_jump_reset_s: float = 1.0
    max_future_s: float = 120.0
    last_ns: int | None = None

    def check(self, stamp_ns: int, now_ns: int | None = None) -> StampVerdict:
        """Classify `stamp_ns`; `now_ns` is the node clock (None or 0 = unknown, e.g. sim time
        before the first /clock). Accepted stamps (OK, RESET) become the new reference."""
        if now_ns and stamp_ns > now_ns + int(self.max_future_s * NS):
            return StampVerdict.FUTURE
        verdict = StampVerdict.OK
        if self.last_ns is not None:
            if stamp_ns == self.last_ns:
                return StampVerdict.DUPLICATE
            if stamp_ns < self.last_ns:
                if self.last_ns - stamp_ns < int(self.time_jump_reset_s * NS):
                    return StampVerdict.BACKWARDS
                verdict = StampVerdict.RESET
        self.last_ns = stamp_ns
        return verdict


T = TypeVar("T")


class StampedBuffer(Generic[T]):
    """The newest `capacity` (stamp ns, value) items in arrival order; lookup of the one nearest a stamp."""

    def __init__(self, capacity: int) -> None:
        self._items: deque[tuple[int, T]] = deque(maxlen=capacity)

    def __len__(self) -> int:
        return len(self._items)

    def add(self, stamp_ns: int, value: T) -> None:
        self._items.append((int(stamp_ns), value))

    def clear(self) -> None:
        self._items.clear()

    def nearest(self, stamp_ns: int, tolerance_s: float) -> T | None:
        """The value whose stamp is nearest `stamp_ns` (the earlier-added one on a tie), None when none
        is within tolerance_s."""
        if not self._items:
            return None
        best_stamp, best = min(self._items, key=lambda item: abs(item[0] - stamp_ns))
        return best if abs(best_stamp - stamp_ns) <= tolerance_s * NS else None


class HasStamp(Protocol):
    stamp_ns: int


S = TypeVar("S", bound=HasStamp)


class StampPairer(Generic[S]):
    """Pairs stream 0 and stream 1 by nearest stamp within `tolerance_s`; latency stays bounded.

    `push(stream, item)` returns (pair or None, dropped items). A pair is (item of stream 0, item of
    stream 1). An unpaired item waits in its stream's queue; items more than `stale_s` behind the newest
    stamp seen, or beyond `queue` per stream, are dropped (returned), and so are the other stream's
    items older than the one a new item pairs with (they can no longer pair with anything newer).
    """

    def __init__(self, *, tolerance_s: float, queue: int, stale_s: float) -> None:
        self.tolerance_ns = int(tolerance_s * NS)
        self.stale_ns = int(stale_s * NS)
        self.queue = queue
        self.queues: tuple[deque[S], deque[S]] = (deque(), deque())
        self.newest_ns = 0

    def reset(self) -> None:
        self.queues[0].clear()
        self.queues[1].clear()
        self.newest_ns = 0

    def waiting(self, stream: int) -> list[S]:
        """The unpaired items of a stream, oldest first."""
        return list(self.queues[stream])

    def take(self, stream: int) -> list[S]:
        """Remove and return the unpaired items of a stream, oldest first."""
        items = list(self.queues[stream])
        self.queues[stream].clear()
        return items

    def push(self, stream: int, item: S) -> tuple[tuple[S, S] | None, list[S]]:
        self.newest_ns = max(self.newest_ns, item.stamp_ns)
        dropped = self._drop_stale()
        other = self.queues[1 - stream]
        best = min(other, key=lambda o: abs(o.stamp_ns - item.stamp_ns), default=None)
        if best is not None and abs(best.stamp_ns - item.stamp_ns) <= self.tolerance_ns:
            while other and other[0] is not best:
                dropped.append(other.popleft())
            other.popleft()
            return ((item, best) if stream == 0 else (best, item)), dropped
        own = self.queues[stream]
        own.append(item)
        while len(own) > self.queue:
            dropped.append(own.popleft())
        return None, dropped

    def _drop_stale(self) -> list[S]:
        limit = self.newest_ns - self.stale_ns
        dropped = []
        for q in self.queues:
            while q and q[0].stamp_ns < limit:
                dropped.append(q.popleft())
        return dropped
