"""Replay a bag through a suite of nodes and record what they publish.

The building block of `seafuse demo`, the replay regression tests, `make bench-suite` and
`make soak`: start the suite's node processes (the `seafuse launch` process manager), record the
output topics with `BagRecorder`, play the input bag with `BagPlayer` (lockstep or timed), then
stop everything in order and return what happened.
"""

from __future__ import annotations

import io
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import rclpy

from seafuse_bags.launcher import Suite
from seafuse_bags.launcher.manager import Launcher
from seafuse_bags.ros.monitor import SuiteMonitor
from seafuse_bags.ros.player import BagPlayer, PlayStats
from seafuse_bags.ros.recorder import BagRecorder


@dataclass
class ReplayResult:
    """Outcome of one `replay_through_suite` call."""

    output_bag: Path
    play: PlayStats
    recorded: dict[str, int] = field(default_factory=dict)
    """Messages recorded per output topic."""
    launcher_exit: int = 0
    """0 when every node ran and shut down cleanly."""
    wall_s: float = 0.0
    log: str = ""
    """The nodes' prefixed log lines."""
    monitor: SuiteMonitor | None = None
    """Last /diagnostics per node and per-process CPU/RSS/fd/thread samples."""


def _wait_until(predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


def replay_through_suite(
    bag_dir: str | Path,
    suite: Suite,
    output_bag: str | Path,
    *,
    record_regex: str,
    expect_topics: tuple[str, ...] = (),
    lockstep: bool = True,
    lockstep_nodes: tuple[str, ...] = (),
    rate: float = 1.0,
    settle_s: float = 2.0,
    ack_timeout_s: float = 60.0,
    discovery_timeout_s: float = 90.0,
    log_dir: str | Path | None = None,
    loop: bool = False,
    max_loops: int | None = None,
) -> ReplayResult:
    """Play `bag_dir` through `suite`, recording topics matching `record_regex` to `output_bag`.

    `expect_topics`: output topics the recorder must have subscribed to before playback starts
    (their publishers are created when the nodes start), so no early output is missed.
    `settle_s`: time given after the last input for late outputs (periodic publishers) before the
    recorder and the nodes are stopped.
    """
    started = time.monotonic()
    log_stream = io.StringIO()
    launcher = Launcher(suite, stream=log_stream, log_dir=log_dir)
    launch_code: list[int] = []
    launch_thread = threading.Thread(
        target=lambda: launch_code.append(launcher.run(install_signal_handlers=False)), daemon=True
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    recorder = BagRecorder(output_bag, regex=record_regex, compression=True, context=context)
    record_thread = threading.Thread(target=recorder.run, daemon=True)
    monitor = SuiteMonitor(context=context)
    try:
        launch_thread.start()
        record_thread.start()
        monitor.start(launcher)
        if expect_topics and not recorder.wait_until_subscribed(expect_topics, timeout_s=discovery_timeout_s):
            raise TimeoutError(f"output topics not discovered within {discovery_timeout_s} s: {expect_topics}")
        if not lockstep:
            # Timed replay starts the clock at once: wait until every node has finished starting
            # (models loaded, first /diagnostics out), so start-up is not counted as dropped input.
            _wait_until(lambda: len(monitor.diagnostics) >= len(suite.nodes), discovery_timeout_s)
        player = BagPlayer(
            bag_dir,
            rate=rate,
            lockstep=lockstep,
            lockstep_nodes=lockstep_nodes,
            ack_timeout_s=ack_timeout_s,
            discovery_timeout_s=discovery_timeout_s,
            wait_for_subscribers=True,
            loop=loop,
            max_loops=max_loops,
            context=context,
        )
        play_stats = player.run()
        time.sleep(settle_s)
    finally:
        monitor.stop()
        recorder.stop()
        record_thread.join(timeout=30)
        launcher.request_stop("replay finished")
        launch_thread.join(timeout=suite.shutdown_timeout_s * 3 + 10)
        rclpy.try_shutdown(context=context)
    return ReplayResult(
        output_bag=Path(output_bag),
        play=play_stats,
        recorded=dict(recorder.stats.per_topic),
        launcher_exit=launch_code[0] if launch_code else 1,
        wall_s=time.monotonic() - started,
        log=log_stream.getvalue(),
        monitor=monitor,
    )
