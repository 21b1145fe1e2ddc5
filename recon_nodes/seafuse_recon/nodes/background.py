"""One background run at a time of a slow node task (preview render, geometry export).

The trainer's timers must not run seconds of CPU in the executor (every input and ack would wait),
so each such task runs in its own thread; a timer tick that finds the previous run still going is
skipped and counted rather than queued.
"""

from __future__ import annotations

import threading
from collections.abc import Callable


class BackgroundJob:
    """Runs `target` in a daemon thread named `name`, never two at once."""

    def __init__(self, target: Callable[[], None], *, name: str) -> None:
        self.target = target
        self.name = name
        self.skipped = 0
        """Starts refused because the previous run was still going."""
        self._thread: threading.Thread | None = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> bool:
        """Start a run; False (and `skipped` counted) when one is still running."""
        if self.running:
            self.skipped += 1
            return False
        self._thread = threading.Thread(target=self.target, name=self.name, daemon=True)
        self._thread.start()
        return True

    def join(self, timeout: float | None = None) -> None:
        if self._thread is not None:
            self._thread.join(timeout=timeout)
