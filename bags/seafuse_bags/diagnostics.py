"""Counters and rates for node diagnostics, kept free of ROS so they are unit-testable.

`NodeDiagnostics` tracks, per input topic, messages received / accepted / rejected (by reason),
the arrival rate and the processing latency; per output topic, the publish count and rate.
The ROS node base turns a snapshot into diagnostic_msgs/DiagnosticStatus.
"""

from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass, field

import numpy as np

_WINDOW = 200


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

    def published(self, topic: str) -> None:
        """Count a published message on an output topic."""
        with self._lock:
            stats = self.outputs[topic]
            stats.published += 1
            stats.times.append(self._clock())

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
                    lat = np.asarray(s.latencies_s) * 1000.0
                    out[f"in {topic} latency_ms.p50"] = f"{np.percentile(lat, 50):.2f}"
                    out[f"in {topic} latency_ms.p95"] = f"{np.percentile(lat, 95):.2f}"
                    out[f"in {topic} latency_ms.max"] = f"{lat.max():.2f}"
            for name, series in sorted(self.timings.items()):
                ms = np.asarray(series) * 1000.0
                out[f"time {name} ms.p50"] = f"{np.percentile(ms, 50):.2f}"
                out[f"time {name} ms.p95"] = f"{np.percentile(ms, 95):.2f}"
            for topic, o in sorted(self.outputs.items()):
                out[f"out {topic} published"] = str(o.published)
                out[f"out {topic} rate_hz"] = f"{_rate(o.times):.2f}"
            out.update(self.values)
            return out
