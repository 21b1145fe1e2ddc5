"""Per-topic stamp checks shared by every node (no ROS imports).

Rules, in order, for a message stamp compared with the previous one on the same topic:
- more than `max_future_s` ahead of the node clock          -> reject "stamp_in_future"
- equal to the previous stamp                               -> reject "duplicate_stamp"
- earlier by less than `time_jump_reset_s`                  -> reject "stamp_backwards" (out of order)
- earlier by `time_jump_reset_s` or more                    -> RESET: a looped replay or a restarted
  source; the node clears its buffers/maps and accepts the message as a new start.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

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
