"""One managed child process: started in its own process group, output prefixed line by line."""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import TextIO

_PR_SET_PDEATHSIG = 1
try:  # looked up before any fork: dlopen in a forked child of a threaded parent could deadlock
    _PRCTL = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux
    _PRCTL = None


def _die_with_parent() -> None:  # pragma: no cover - runs in the forked child
    """Ask Linux to SIGTERM the child if the launcher dies without cleaning up (e.g. SIGKILL)."""
    if _PRCTL is not None:
        _PRCTL(_PR_SET_PDEATHSIG, int(signal.SIGTERM))


class LineSink:
    """Writes prefixed lines from several reader threads without interleaving them."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self._lock = threading.Lock()

    def write(self, prefix: str, line: str) -> None:
        with self._lock:
            try:
                self.stream.write(f"{prefix}{line.rstrip()}\n")
                self.stream.flush()
            except (BrokenPipeError, ValueError):
                # Reader gone (`| head`) or stream closed: keep draining the children's pipes so
                # they never block on a full pipe, and drop the text.
                pass


def describe_exit(code: int | None) -> str:
    """'exit code 1' / 'killed by SIGKILL' / 'running'."""
    if code is None:
        return "running"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class ManagedProcess:
    """A node's process across respawns: start, signal, poll; output goes to a LineSink."""

    def __init__(self, label: str, command: list[str], env: dict[str, str], sink: LineSink, *, log_dir=None) -> None:
        self.label = label
        self.command = command
        self.env = env
        self.sink = sink
        self.prefix = f"[{label}] "
        self.log_path = Path(log_dir) / f"{label}.log" if log_dir else None
        self.popen: subprocess.Popen | None = None
        self.starts = 0
        self.started_at = 0.0
        self._reader: threading.Thread | None = None

    @property
    def pid(self) -> int | None:
        return self.popen.pid if self.popen is not None else None

    def start(self) -> None:
        """Start (or restart) the process; its stdout and stderr are merged and prefixed."""
        self.popen = subprocess.Popen(
            self.command,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            env=self.env,
            text=True,
            errors="replace",
            bufsize=1,
            # Own process group: a terminal Ctrl-C reaches only the launcher, which then stops the
            # children in order instead of all of them racing on the same SIGINT.
            process_group=0,
            preexec_fn=_die_with_parent,
        )
        self.starts += 1
        self.started_at = time.monotonic()
        self._reader = threading.Thread(target=self._pump, args=(self.popen,), daemon=True, name=f"log-{self.label}")
        self._reader.start()

    def _pump(self, popen: subprocess.Popen) -> None:
        log = self.log_path.open("a") if self.log_path else None
        try:
            for line in popen.stdout:
                self.sink.write(self.prefix, line)
                if log is not None:
                    log.write(line)
                    log.flush()
        finally:
            popen.stdout.close()
            if log is not None:
                log.close()

    def poll(self) -> int | None:
        """The exit code once it has ended (negative: killed by that signal), else None."""
        if self.popen is None:
            return None
        code = self.popen.poll()
        if code is not None and self._reader is not None:
            self._reader.join(timeout=2.0)  # flush the last lines before reporting the exit
        return code

    def running(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    def send(self, sig: int) -> None:
        """Signal the process (not its group: a node forwards nothing, and a group kill would also
        hit grandchildren that handle their own shutdown)."""
        if self.running():
            with contextlib.suppress(ProcessLookupError):
                self.popen.send_signal(sig)

    def kill_group(self) -> None:
        """Last resort: SIGKILL the whole process group (the node and anything it started)."""
        if self.popen is not None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.popen.pid, signal.SIGKILL)
