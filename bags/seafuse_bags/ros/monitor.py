"""Watch a running suite: the nodes' latest /diagnostics and their processes' CPU, RSS, open
file descriptors and threads (psutil), sampled periodically from a background thread."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import psutil
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor


@dataclass
class ProcessSample:
    t_s: float
    cpu_pct: float
    rss_mb: float
    fds: int
    threads: int


@dataclass
class SuiteMonitor:
    """Start with `start(launcher)`, stop with `stop()`; then read `diagnostics` and `samples`."""

    context: object = None
    period_s: float = 0.5
    diagnostics: dict[str, dict[str, str]] = field(default_factory=dict)
    """Latest /diagnostics values per node (status name without the 'seafuse: ' prefix)."""
    samples: dict[str, list[ProcessSample]] = field(default_factory=dict)
    """Per node label: process samples over time (respawned processes continue the series)."""
    _stop: threading.Event = field(default_factory=threading.Event)
    _threads: list = field(default_factory=list)

    def start(self, launcher) -> None:
        self._threads = [
            threading.Thread(target=self._spin, daemon=True),
            threading.Thread(target=self._sample, args=(launcher,), daemon=True),
        ]
        for t in self._threads:
            t.start()

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=10)

    def _spin(self) -> None:
        node = rclpy.create_node("seafuse_suite_monitor", context=self.context)
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(node)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        try:
            while not self._stop.is_set():
                executor.spin_once(timeout_sec=0.1)
        finally:
            executor.shutdown()
            node.destroy_node()

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            name = status.name.removeprefix("seafuse: ")
            self.diagnostics[name] = {kv.key: kv.value for kv in status.values}

    def _sample(self, launcher) -> None:
        t0 = time.monotonic()
        procs: dict[int, psutil.Process] = {}
        while not self._stop.wait(self.period_s):
            for state in launcher.nodes:
                pid = state.proc.pid
                if pid is None:
                    continue
                try:
                    proc = procs.setdefault(pid, psutil.Process(pid))
                    with proc.oneshot():
                        sample = ProcessSample(
                            t_s=time.monotonic() - t0,
                            cpu_pct=proc.cpu_percent(),
                            rss_mb=proc.memory_info().rss / 2**20,
                            fds=proc.num_fds(),
                            threads=proc.num_threads(),
                        )
                except psutil.Error:
                    continue
                self.samples.setdefault(state.spec.label, []).append(sample)
