"""Counters and rates for node diagnostics, kept free of ROS so they are unit-testable.

`NodeDiagnostics` tracks, per input topic, messages received / accepted / rejected (by reason),
the arrival rate and the processing latency; per output topic, the publish count, rate and output
age (how old the input behind a published message is, `InputAges.output_age_s`); and named faults (e.g. a checkpoint the disk could not take) that raise the level until cleared.
`InputAges` tracks how old each input topic's newest message is and grades it OK/WARN/ERROR.
The ROS node base turns a snapshot into diagnostic_msgs/DiagnosticStatus.
"""

from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass, field

import numpy as np

_WINDOW = 200
OK, WARN, ERROR = 0, 1, 2
"""diagnostic_msgs/DiagnosticStatus levels."""


def _ms_summary(key: str, seconds) -> dict[str, str]:
    """p50 / p95 / max of durations in seconds, as milliseconds with two decimals, under `key`.p50 etc."""
    ms = np.asarray(seconds) * 1000.0
    return {f"{key}.p50": f"{np.percentile(ms, 50):.2f}", f"{key}.p95": f"{np.percentile(ms, 95):.2f}",
            f"{key}.max": f"{ms.max():.2f}"}  # fmt: skip


def _rate(stamps: collections.deque) -> float:
    if len(stamps) < 2:
        return 0.0
    span = stamps[-1] - stamps[0]
    return (len(stamps) - 1) / span if span > 0 else 0.0


@dataclass
class InputStats:
    """Counters of one input topic."""

    received: int = 0
    accepted: int = 0
    rejected: collections.Counter = field(default_factory=collections.Counter)
    arrivals: collections.deque = field(default_factory=lambda: collections.deque(maxlen=_WINDOW))
    latencies_s: collections.deque = field(default_factory=lambda: collections.deque(maxlen=_WINDOW))


@dataclass
class OutputStats:
    """Counters of one output topic."""

    published: int = 0
    times: collections.deque = field(default_factory=lambda: collections.deque(maxlen=_WINDOW))
    ages_s: collections.deque = field(default_factory=lambda: collections.deque(maxlen=_WINDOW))


class WarnThrottle:
    """Allows one warning per reason per period and counts the ones it suppressed."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self._last: dict[str, float] = {}
        self._suppressed: collections.Counter = collections.Counter()

    def allow(self, reason: str, now: float | None = None) -> tuple[bool, int]:
        """Return (warn now?, number of warnings suppressed since the last one for this reason)."""
        now = time.monotonic() if now is None else now
        last = self._last.get(reason)
        if last is not None and now - last < self.period_s:
            self._suppressed[reason] += 1
            return False, 0
        self._last[reason] = now
        return True, self._suppressed.pop(reason, 0)


class NodeDiagnostics:
    """Thread-safe counters of a node's inputs and outputs."""

    def __init__(self, clock=time.monotonic) -> None:
        self._clock = clock
        self._lock = threading.Lock()
        self.inputs: dict[str, InputStats] = collections.defaultdict(InputStats)
        self.outputs: dict[str, OutputStats] = collections.defaultdict(OutputStats)
        self.values: dict[str, str] = {}
        self.timings: dict[str, collections.deque] = collections.defaultdict(lambda: collections.deque(maxlen=_WINDOW))
        self.level_override: tuple[int, str] | None = None
        self.faults: dict[str, tuple[int, str]] = {}
        """Named conditions that raise the level: key -> (level, message)."""

    def set_fault(self, key: str, level: int, message: str) -> None:
        """Raise the node's level to `level` with `message` until `clear_fault(key)`."""
        with self._lock:
            self.faults[key] = (int(level), message)

    def clear_fault(self, key: str) -> None:
        with self._lock:
            self.faults.pop(key, None)

    def worst_fault(self) -> tuple[int, str] | None:
        """(highest level, its messages joined) of the current faults, None without any."""
        with self._lock:
            if not self.faults:
                return None
            level = max(lv for lv, _ in self.faults.values())
            return level, "; ".join(m for lv, m in self.faults.values() if lv == level)

    def fault_messages(self) -> list[str]:
        """The current faults as "name: message", sorted by name (empty without any)."""
        with self._lock:
            return [f"{key}: {message}" for key, (_level, message) in sorted(self.faults.items())]

    def received(self, topic: str) -> None:
        """Count an arriving message on an input topic."""
        with self._lock:
            stats = self.inputs[topic]
            stats.received += 1
            stats.arrivals.append(self._clock())

    def accepted(self, topic: str, latency_s: float) -> None:
        """Count a message that was processed, with its processing latency in seconds."""
        with self._lock:
            stats = self.inputs[topic]
            stats.accepted += 1
            stats.latencies_s.append(float(latency_s))

    def rejected(self, topic: str, reason: str) -> None:
        """Count a rejected message under a short reason key (e.g. 'bad_encoding')."""
        with self._lock:
            self.inputs[topic].rejected[reason] += 1

    def timing(self, name: str, seconds: float) -> None:
        """Record one duration of a named processing stage (e.g. 'inference'), seconds."""
        with self._lock:
            self.timings[name].append(float(seconds))

    def published(self, topic: str, age_s: float | None = None) -> None:
        """Count a published message on an output topic, with its output age in seconds when known."""
        with self._lock:
            stats = self.outputs[topic]
            stats.published += 1
            stats.times.append(self._clock())
            if age_s is not None:
                stats.ages_s.append(float(age_s))

    def set_value(self, key: str, value) -> None:
        """Set a free-form key shown in diagnostics (e.g. 'mode': 'camera_only')."""
        with self._lock:
            self.values[key] = str(value)

    def total_rejected(self) -> int:
        with self._lock:
            return sum(sum(s.rejected.values()) for s in self.inputs.values())

    def snapshot(self) -> dict[str, str]:
        """Flat {key: value} view of every counter, rate and latency percentile."""
        with self._lock:
            out: dict[str, str] = {}
            for topic, s in sorted(self.inputs.items()):
                out[f"in {topic} received"] = str(s.received)
                out[f"in {topic} accepted"] = str(s.accepted)
                out[f"in {topic} rejected"] = str(sum(s.rejected.values()))
                for reason, n in sorted(s.rejected.items()):
                    out[f"in {topic} rejected.{reason}"] = str(n)
                out[f"in {topic} rate_hz"] = f"{_rate(s.arrivals):.2f}"
                if s.latencies_s:
                    out.update(_ms_summary(f"in {topic} latency_ms", s.latencies_s))
            for name, series in sorted(self.timings.items()):
                ms = np.asarray(series) * 1000.0
                out[f"time {name} ms.p50"] = f"{np.percentile(ms, 50):.2f}"
                out[f"time {name} ms.p95"] = f"{np.percentile(ms, 95):.2f}"
            for topic, o in sorted(self.outputs.items()):
                out[f"out {topic} published"] = str(o.published)
                out[f"out {topic} rate_hz"] = f"{_rate(o.times):.2f}"
                if o.ages_s:
                    out.update(_ms_summary(f"out {topic} age_ms", o.ages_s))
            out.update(self.values)
            return out


class InputAges:
    """How old each input topic's newest message is, and the level that age gives (no ROS).

    Two clocks, the larger age wins: the node clock (time since the message arrived; sim time in
    a replay with /clock) and header stamps (how far the newest stamp on any input is ahead of this
    topic's newest), so a lockstep replay, which runs faster than its bag, still shows a gap in bag
    time. A topic is graded only once it has delivered a message: an input that never came is
    reported as "never" but does not raise the level (optional inputs, start-up).

    Output age (`output_age_s`): how old the input behind an output is when the output is published,
    i.e. publish time minus the output's header stamp (the input's stamp), less the clock offset
    between stamps and the node clock. The offset is the smallest arrival-minus-stamp seen on any
    input since the last reset: a replayed bag's stamps are decades old, and on a robot with synced
    clocks it is the fastest transport delay. So the age counts time spent waiting in the
    middleware's queue, in the node's own pending buffers and in processing; a queue that grows
    without bound shows as an age that grows with the run.
    """

    def __init__(self, warn_s: float, error_s: float) -> None:
        self.warn_s = warn_s
        self.error_s = error_s
        self._last: dict[str, tuple[int, int | None]] = {}  # topic -> (clock ns, stamp ns or None)
        self._topics: dict[str, bool] = {}  # topic -> graded
        self._newest_stamp: int | None = None
        self._offset_ns: int | None = None  # smallest (clock - stamp) of any arrival
        self._lock = threading.Lock()

    def watch(self, topic: str, *, graded: bool = True) -> None:
        """Report `topic`'s age; `graded=False`: report it but never raise the level (event topics)."""
        with self._lock:
            self._topics[topic] = graded

    def arrived(self, topic: str, clock_ns: int, stamp_ns: int | None) -> None:
        """A message on `topic` arrived at node time `clock_ns`, stamped `stamp_ns` (None: no header)."""
        with self._lock:
            self._topics.setdefault(topic, True)
            self._last[topic] = (int(clock_ns), stamp_ns)
            if stamp_ns is not None and (self._newest_stamp is None or stamp_ns > self._newest_stamp):
                self._newest_stamp = stamp_ns
            if stamp_ns is not None and (self._offset_ns is None or clock_ns - stamp_ns < self._offset_ns):
                self._offset_ns = int(clock_ns) - stamp_ns

    def reset(self) -> None:
        """Forget every arrival (a replay loop restarts the stamps)."""
        with self._lock:
            self._last.clear()
            self._newest_stamp = None
            self._offset_ns = None

    def output_age_s(self, stamp_ns: int, clock_ns: int) -> float | None:
        """Age (s) at node time `clock_ns` of an output stamped `stamp_ns` (class doc); None before any input."""
        with self._lock:
            if self._offset_ns is None:
                return None
            return max(clock_ns - stamp_ns - self._offset_ns, 0) / 1e9

    def age_s(self, topic: str, clock_ns: int) -> float | None:
        """Seconds since `topic`'s newest message (None before the first one)."""
        with self._lock:
            return self._age(topic, clock_ns)

    def _age(self, topic: str, clock_ns: int) -> float | None:
        last = self._last.get(topic)
        if last is None:
            return None
        age = max(clock_ns - last[0], 0)
        if last[1] is not None and self._newest_stamp is not None:
            age = max(age, self._newest_stamp - last[1])
        return age / 1e9

    def stale(self, topic: str) -> bool:
        """True when `topic` delivered before and the newest stamp on any input is more than the WARN
        threshold ahead of its newest stamp. Header stamps only, not the node clock: a node that changes
        its output on it (a fallback) then does the same in every replay of a bag, however loaded."""
        with self._lock:
            last = self._last.get(topic)
            if last is None or last[1] is None or self._newest_stamp is None:
                return False
            return self._newest_stamp - last[1] > self.warn_s * 1e9

    def grade(self, clock_ns: int) -> tuple[int, str, dict[str, str]]:
        """(level, message, {diagnostics key: age}) over every watched topic."""
        with self._lock:
            ages = {topic: self._age(topic, clock_ns) for topic in sorted(self._topics)}
            graded = {t: a for t, a in ages.items() if a is not None and self._topics[t]}
        values = {f"in {t} age_s": "never" if a is None else f"{a:.1f}" for t, a in ages.items()}
        level, parts = OK, []
        for topic, age in graded.items():
            if age > self.error_s:
                level = ERROR
                parts.append(f"{topic} silent {age:.0f} s")
            elif age > self.warn_s:
                level = max(level, WARN)
                parts.append(f"{topic} stale {age:.1f} s")
        return level, ", ".join(parts), values
