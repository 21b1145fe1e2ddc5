"""`seafuse bag record` as a child process, for harnesses that record a suite's outputs.

Why not a `BagRecorder` thread in the harness's own process: Fast DDS reads its XML profile once,
when a process creates its first participant, so a harness (a pytest session, `seafuse demo`)
cannot give its in-process recorder the transport the launched nodes get (UDP with 4 MiB socket
buffers, launcher/dds.py). With the 208 KiB Linux default, an output near that size (the ICP
node's /icp/local_map reaches 208 kB on the harbor bag) lost fragments whenever the receiving
thread fell behind on a loaded 2-core CI machine; the repair waits for the writer's next
heartbeat (3 s by default), and a sample repaired after the replay ended, or overwritten in the
writer's history first, was simply missing from the recording: two lockstep replays of one bag
then differed. The CLI applies the nodes' DDS choice to itself before `rclpy.init()`.

    with RecorderProcess(out_bag, regex=r"^/icp/", stream=sys.stdout, log_dir="out/logs") as rec:
        rec.wait_until_recording(["/icp/odom"], timeout_s=30.0)
        ...  # play
    rec.per_topic  # messages per topic, from the closed bag
"""

from __future__ import annotations

import io
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from seafuse_bags.bagio import BagError, BagReader
from seafuse_ros.launcher.process import LineSink, ManagedProcess

# The recorder's log lines for each topic it subscribes or gives up on (recorder.py `_subscribe`).
_RECORDING = re.compile(r"(?<!not )\brecording (/\S+) \(")
_SKIPPED = re.compile(r"\bnot recording (/\S+):")


class RecorderError(RuntimeError):
    """The recorder process ended with an error or did not stop when asked."""


class _RecorderLines(LineSink):
    """The recorder's output lines: written on to `stream` like a node's (prefixed), kept for errors, and
    parsed once each for the topics they say it records or gave up on."""

    def __init__(self, stream: TextIO | None) -> None:
        super().__init__(stream if stream is not None else io.StringIO())
        self.lines: list[str] = []
        self.recording: set[str] = set()
        self.skipped: set[str] = set()

    def write(self, prefix: str, line: str) -> None:
        super().write(prefix, line)
        with self._lock:
            self.lines.append(line.rstrip("\n"))
            if match := _RECORDING.search(line):
                self.recording.add(match.group(1))
            elif match := _SKIPPED.search(line):
                self.skipped.add(match.group(1))

    def snapshot(self) -> tuple[list[str], set[str], set[str]]:
        """Copies of (lines, recording, skipped), taken while no line is being added."""
        with self._lock:
            return list(self.lines), set(self.recording), set(self.skipped)


class RecorderProcess:
    """Runs `python -m seafuse_ros.cli bag record` until `stop()`, as the launcher runs a node
    (`ManagedProcess`: own process group, ended with its parent, output prefixed `[recorder] `)."""

    def __init__(
        self,
        output_bag: str | Path,
        *,
        regex: str,
        compression: bool = True,
        node_name: str = "seafuse_replay_recorder",
        stream: TextIO | None = None,
        log_dir: str | Path | None = None,
    ) -> None:
        """`stream`: where its output lines go besides `lines` (e.g. the launcher's log stream);
        `log_dir`: also written to log_dir/recorder.log."""
        self.output_bag = Path(output_bag)
        self.node_name = node_name
        self.per_topic: dict[str, int] = {}
        """Messages per topic in the closed bag (filled by `stop()`)."""
        command = [sys.executable, "-m", "seafuse_ros.cli", "bag", "record", "-o", str(self.output_bag)]
        command += ["--regex", regex, "--node-name", node_name] + (["--zstd"] if compression else [])
        self._lines = _RecorderLines(stream)
        self._process = ManagedProcess("recorder", command, dict(os.environ), self._lines, log_dir=log_dir)

    # -- lifecycle ---------------------------------------------------------------------------------
    def start(self) -> None:
        self._process.start()

    def __enter__(self) -> RecorderProcess:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop(check=exc[0] is None)

    @property
    def lines(self) -> list[str]:
        return self._lines.snapshot()[0]

    @property
    def recording(self) -> set[str]:
        """Topics the recorder has subscribed so far (from its log)."""
        return self._lines.snapshot()[1]

    @property
    def skipped(self) -> set[str]:
        """Topics the recorder will not record (e.g. a message type it cannot decode)."""
        return self._lines.snapshot()[2]

    @property
    def log(self) -> str:
        return "\n".join(self.lines)

    def wait_until_recording(self, topics: Sequence[str], *, timeout_s: float) -> bool:
        """Block until the recorder has subscribed (or given up on) all `topics`; False on timeout
        or when the process ended first."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if set(topics) <= self.recording | self.skipped:
                return True
            if self._process.poll() is not None:
                return False
            time.sleep(0.05)
        return False

    def stop(self, *, timeout_s: float = 30.0, check: bool = True) -> dict[str, int]:
        """SIGINT (the CLI then closes the bag), wait, then count the bag's messages per topic.

        Raises RecorderError (with `check`) when the process failed or had to be killed."""
        popen = self._process.popen
        if popen is None:
            return self.per_topic
        killed = False
        if self._process.running():
            self._process.send(signal.SIGINT)
            try:
                popen.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self._process.kill_group()
                popen.wait()
                killed = True
        code = self._process.poll()  # joins the log reader: the last lines are in
        self._process.popen = None
        if check and (killed or code != 0):
            what = f"did not stop within {timeout_s:g} s" if killed else f"exited with {code}"
            raise RecorderError(f"bag recorder {what}:\n{self.log[-4000:]}")
        self.per_topic = _count_messages(self.output_bag)
        return self.per_topic


def _count_messages(bag: Path) -> dict[str, int]:
    try:
        with BagReader(bag) as reader:
            return {topic: info.count for topic, info in reader.topic_info.items() if info.count}
    except BagError:
        return {}
