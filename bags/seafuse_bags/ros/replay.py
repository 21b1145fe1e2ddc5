"""Replay a bag through a suite of nodes and record what they publish.

The building block of `seafuse demo`, the replay regression tests, `make bench-suite` and
`make soak`: start the suite's node processes (the `seafuse launch` process manager), record the
output topics with `seafuse bag record` in a child process (record_process.py says why not in
this process), play the input bag with `BagPlayer` (lockstep or timed), then
stop everything in order and return what happened.
"""

from __future__ import annotations

import io
import re
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import rclpy

from seafuse_bags.ros.monitor import SuiteMonitor
from seafuse_bags.ros.player import BagPlayer, PlayStats
from seafuse_bags.ros.record_process import RecorderProcess
from seafuse_bags.ros.recorder import HIDDEN_TOPICS as RECORDER_HIDDEN
from seafuse_ros.launcher import Suite
from seafuse_ros.launcher.manager import Launcher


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
    publishers: dict[str, list[str]] = field(default_factory=dict)
    """Per recorded output topic, the fully qualified names of the nodes publishing it (before playback)."""


def _wait_until(predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


def _output_topics(graph, regex: str) -> set[str]:
    """Topics matching `regex` that some other participant publishes (the nodes' outputs)."""
    pattern = re.compile(regex)
    return {
        topic
        for topic, _ in graph.get_topic_names_and_types()
        if pattern.search(topic) and topic not in RECORDER_HIDDEN and graph.count_publishers(topic) > 0
    }


def _publisher_names(graph, topic: str) -> list[str]:
    """Fully qualified names of the nodes publishing `topic` (the graph node itself excluded)."""
    names = {f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in graph.get_publishers_info_by_topic(topic)}
    return sorted(names - {graph.get_fully_qualified_name()})


def _recorder_subscribed(graph, recorder: RecorderProcess, topics: list[str]) -> bool:
    """The recorder logged a subscription for each topic (or gave it up), and the graph shows it."""
    wanted = set(topics) - recorder.skipped
    if not wanted <= recorder.recording:
        return False
    return all(
        any(info.node_name == recorder.node_name for info in graph.get_subscriptions_info_by_topic(topic))
        for topic in wanted
    )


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

    Playback starts once every node has published /diagnostics and the recorder has subscribed every
    topic matching `record_regex` that has a publisher then, so no early output is missed.
    `expect_topics`: further topics the recorder must have subscribed before playback starts.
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
    recorder = RecorderProcess(output_bag, regex=record_regex, compression=True, stream=log_stream, log_dir=log_dir)
    monitor = SuiteMonitor(context=context)
    graph = rclpy.create_node("seafuse_replay_graph", context=context)
    play_stats = PlayStats()
    publishers: dict[str, list[str]] = {}
    try:
        launch_thread.start()
        recorder.start()
        monitor.start(launcher)
        # Every node has published /diagnostics, so its output publishers exist; play only once the
        # recorder records all of them (and the graph shows its subscriptions), or the first outputs
        # of a replay could be missed in one run and not the next.
        _wait_until(lambda: len(monitor.diagnostics) >= len(suite.nodes), discovery_timeout_s)
        outputs = sorted(set(expect_topics) | _output_topics(graph, record_regex))
        if not _wait_until(lambda: _recorder_subscribed(graph, recorder, outputs), discovery_timeout_s):
            missing = sorted(set(outputs) - recorder.recording)
            raise TimeoutError(f"the recorder did not subscribe within {discovery_timeout_s} s: {missing}")
        publishers = {topic: _publisher_names(graph, topic) for topic in outputs}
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
        recorded = recorder.stop(check=False)
        launcher.request_stop("replay finished")
        launch_thread.join(timeout=suite.shutdown_timeout_s * 3 + 10)
        graph.destroy_node()
        rclpy.try_shutdown(context=context)
    return ReplayResult(
        output_bag=Path(output_bag),
        play=play_stats,
        recorded=recorded,
        launcher_exit=launch_code[0] if launch_code else 1,
        wall_s=time.monotonic() - started,
        log=log_stream.getvalue(),
        monitor=monitor,
        publishers=publishers,
    )
