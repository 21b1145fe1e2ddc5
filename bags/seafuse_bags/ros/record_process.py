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

    with RecorderProcess(out_bag, regex=r"^/icp/", node_name="replay_recorder") as rec:
        rec.wait_until_recording(["/icp/odom"], timeout_s=30.0)
        ...  # play
    rec.per_topic  # messages per topic, from the closed bag
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from seafuse_bags.bagio import BagError, BagReader

# The recorder's log lines for each topic it subscribes or gives up on (recorder.py `_subscribe`).
_RECORDING = re.compile(r"(?<!not )\brecording (/\S+) \(")
_SKIPPED = re.compile(r"\bnot recording (/\S+):")


class RecorderError(RuntimeError):
    """The recorder process ended with an error or did not stop when asked."""


class RecorderProcess:
    """Runs `python -m seafuse_bags.cli bag record` until `stop()`; collects its output lines."""

    def __init__(
        self,
        output_bag: str | Path,
        *,
        regex: str,
        compression: bool = True,
        node_name: str = "seafuse_replay_recorder",
        log_path: str | Path | None = None,
    ) -> None:
        self.output_bag = Path(output_bag)
        self.node_name = node_name
        self.log_path = Path(log_path) if log_path else None
        self.lines: list[str] = []
        self.per_topic: dict[str, int] = {}
        """Messages per topic in the closed bag (filled by `stop()`)."""
        self._command = [sys.executable, "-m", "seafuse_bags.cli", "bag", "record", "-o", str(self.output_bag)]
        self._command += ["--regex", regex, "--node-name", node_name] + (["--zstd"] if compression else [])
        self._proc: subprocess.Popen | None = None
        self._reader: threading.Thread | None = None
        self._lock = threading.Lock()

    # -- lifecycle ---------------------------------------------------------------------------------
    def start(self) -> None:
        self._proc = subprocess.Popen(self._command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self._reader = threading.Thread(target=self._pump, name="recorder_log", daemon=True)
        self._reader.start()

    def __enter__(self) -> RecorderProcess:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop(check=exc[0] is None)

    def _pump(self) -> None:
        for line in self._proc.stdout:
            with self._lock:
                self.lines.append(line.rstrip("\n"))

    @property
    def recording(self) -> set[str]:
        """Topics the recorder has subscribed so far (from its log)."""
        with self._lock:
            return {m.group(1) for line in self.lines if (m := _RECORDING.search(line))}

    @property
    def skipped(self) -> set[str]:
        """Topics the recorder will not record (e.g. a message type it cannot decode)."""
        with self._lock:
            return {m.group(1) for line in self.lines if (m := _SKIPPED.search(line))}

    @property
    def log(self) -> str:
        with self._lock:
            return "\n".join(self.lines)

    def wait_until_recording(self, topics: Sequence[str], *, timeout_s: float) -> bool:
        """Block until the recorder has subscribed (or given up on) all `topics`; False on timeout
        or when the process ended first."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if set(topics) <= self.recording | self.skipped:
                return True
            if self._proc is not None and self._proc.poll() is not None:
                return False
            time.sleep(0.05)
        return False

    def stop(self, *, timeout_s: float = 30.0, check: bool = True) -> dict[str, int]:
        """SIGINT (the CLI then closes the bag), wait, then count the bag's messages per topic.

        Raises RecorderError (with `check`) when the process failed or had to be killed."""
        if self._proc is None:
            return self.per_topic
        killed = False
        if self._proc.poll() is None:
            self._proc.send_signal(signal.SIGINT)
            try:
                self._proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
                killed = True
        self._reader.join(timeout=5.0)
        if self.log_path is not None:
            self.log_path.parent.mkdir(parents=True, exist_ok=True)
            self.log_path.write_text(self.log + "\n")
        code, self._proc = self._proc.returncode, None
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
