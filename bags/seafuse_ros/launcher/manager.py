"""The process manager behind `seafuse launch`: start a suite, respawn per policy, stop in order.

Exit code of `run()`: 0 when every node ran until the launcher stopped it and then exited cleanly
(a crash that a respawn recovered from is logged, not a failure); 1 when a node ended in failure
(non-zero exit with no respawn left, exit code 2 = invalid parameters, or it needed SIGTERM/SIGKILL
at shutdown).
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import TextIO

from seafuse_ros.launcher.command import describe_command, process_command
from seafuse_ros.launcher.dds import choose_dds, profile_dir
from seafuse_ros.launcher.process import LineSink, ManagedProcess, describe_exit
from seafuse_ros.launcher.suite import NodeSpec, Suite

CONFIG_ERROR_EXIT = 2  # SeaFuse nodes exit 2 on invalid parameters: respawning cannot help
STACK_DUMP_WAIT_S = 1.0  # time a hung node gets to print its stacks before SIGKILL
SHUTDOWN_MARGIN_S = 15.0  # past its own shutdown budget plus this, the launcher prints its stacks


@dataclass
class NodeState:
    """Bookkeeping for one node across its respawns."""

    spec: NodeSpec
    proc: ManagedProcess
    respawns: int = 0
    respawn_at: float | None = None
    final: str = ""
    failed: bool = False
    history: list[str] = field(default_factory=list)

    @property
    def done(self) -> bool:
        return bool(self.final)


def child_env(suite: Suite, spec: NodeSpec, dds_env: dict[str, str] | None = None) -> dict[str, str]:
    """Launcher environment + DDS choice + suite env + node env; unbuffered Python so log lines
    arrive live. The suite's and node's own env win over the DDS choice."""
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    env.update(dds_env or {})
    env.update(suite.env)
    env.update(spec.env)
    return env


class Launcher:
    """Runs a suite's nodes as child processes until stopped (SIGINT/SIGTERM or request_stop())."""

    def __init__(self, suite: Suite, *, stream: TextIO | None = None, log_dir=None, poll_s: float = 0.05) -> None:
        suite.validate()  # suites built in code (demo, replay) get the same checks as loaded files
        self.suite = suite
        self.sink = LineSink(stream or sys.stdout)
        self.poll_s = poll_s
        self._stop = threading.Event()
        self._stop_reason = ""
        # Filled by the signal handler, read by the main loop: the handler itself takes no lock and
        # writes nothing (a handler runs between two bytecodes of the main thread, which may hold
        # the log lock or the stop event's lock at that moment).
        self._signals: list[int] = []
        self._signals_seen = 0
        if log_dir:
            os.makedirs(log_dir, exist_ok=True)
        self.dds = choose_dds(suite.dds_profile, os.environ, profiles=profile_dir())
        self.nodes = [
            NodeState(spec, ManagedProcess(spec.label, process_command(spec), child_env(suite, spec, self.dds.env), self.sink,
                                           log_dir=log_dir))
            for spec in suite.nodes
        ]  # fmt: skip

    def log(self, text: str) -> None:
        self.sink.write("[launch] ", text)

    def request_stop(self, reason: str = "stop requested") -> None:
        if not self._stop.is_set():
            self._stop_reason = reason
        self._stop.set()

    def _on_signal(self, signum, _frame) -> None:
        self._signals.append(signum)  # list.append is atomic; everything else happens in _take_signals

    def _take_signals(self) -> None:
        """Act on the signals received since the last call: the first stops the suite, a second
        one kills every node now."""
        while self._signals_seen < len(self._signals):
            name = signal.Signals(self._signals[self._signals_seen]).name
            self._signals_seen += 1
            if self._stop.is_set():
                self.log(f"{name} again: killing all nodes now")
                for node in self.nodes:
                    node.proc.kill_group()
            self.request_stop(f"received {name}")

    # -- main loop -----------------------------------------------------------------------------
    def run(self, *, install_signal_handlers: bool = True) -> int:
        """Start every node, supervise until stopped or all ended, shut down; returns the exit code."""
        previous = {}
        if install_signal_handlers:
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, self._on_signal)
        try:
            self.log(f"suite {self.suite.name!r}: starting {len(self.nodes)} node(s); {self.dds.note}")
            for node in self.nodes:
                self._start(node)
            while not self._stop.is_set():
                self._supervise()
                if all(node.done for node in self.nodes):
                    self.request_stop("all nodes have ended")
                    break
                self._stop.wait(self.poll_s)
                self._take_signals()
            self.log(f"shutting down ({self._stop_reason})")
            if install_signal_handlers:
                # A launcher stuck past its own shutdown budget prints where (stderr), as a node does.
                faulthandler.dump_traceback_later(self.shutdown_budget_s() + SHUTDOWN_MARGIN_S)
            self._shutdown()
        finally:
            if install_signal_handlers:
                faulthandler.cancel_dump_traceback_later()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        return self._summary()

    def shutdown_budget_s(self) -> float:
        """The longest an orderly shutdown can take: SIGINT, SIGTERM and SIGKILL each wait the
        suite's timeout, plus the stack dump."""
        return 3 * self.suite.shutdown_timeout_s + STACK_DUMP_WAIT_S

    def _start(self, node: NodeState) -> None:
        node.proc.start()
        node.respawn_at = None
        what = "started" if node.proc.starts == 1 else f"respawned ({node.respawns})"
        self.log(f"{node.spec.label} {what}, pid {node.proc.pid}: {describe_command(node.proc.command)}")

    def _supervise(self) -> None:
        now = time.monotonic()
        for node in self.nodes:
            if node.done:
                continue
            if node.respawn_at is not None:
                if now >= node.respawn_at:
                    self._start(node)
                continue
            code = node.proc.poll()
            if code is not None:
                self._on_exit(node, code, now)

    def _on_exit(self, node: NodeState, code: int, now: float) -> None:
        spec, policy = node.spec, node.spec.policy
        what = describe_exit(code)
        node.history.append(what)
        budget_left = policy.max_respawns < 0 or node.respawns < policy.max_respawns
        if code == CONFIG_ERROR_EXIT:
            self._end(node, f"{what} (invalid parameters: not respawned)", failed=True)
        elif policy.respawn and budget_left:
            node.respawns += 1
            node.respawn_at = now + policy.respawn_delay
            self.log(
                f"{spec.label} ended unexpectedly ({what}); respawn {node.respawns}"
                f"{'' if policy.max_respawns < 0 else f'/{policy.max_respawns}'} in {policy.respawn_delay:g} s"
            )
        else:
            reason = " (no respawn left)" if policy.respawn else ""
            self._end(node, f"{what}{reason}", failed=code != 0)
        if node.done and spec.required:
            self.request_stop(f"required node {spec.label} ended")

    def _end(self, node: NodeState, final: str, *, failed: bool) -> None:
        node.final, node.failed = final, failed
        self.log(f"{node.spec.label} ended: {final}")

    # -- shutdown ------------------------------------------------------------------------------
    def _shutdown(self) -> None:
        """SIGINT to every running node, then SIGTERM, then SIGKILL, each after the timeout."""
        for node in self.nodes:
            if node.respawn_at is not None and not node.done:
                self._end(node, "respawn cancelled by shutdown", failed=False)
        steps = [(signal.SIGINT, False), (signal.SIGTERM, True), (signal.SIGKILL, True)]
        for sig, escalated in steps:
            alive = [n for n in self.nodes if not n.done and n.proc.running()]
            if not alive:
                break
            if sig == signal.SIGKILL:
                self._dump_stacks(alive)
            if escalated:
                self.log(f"{', '.join(n.spec.label for n in alive)} still running: sending {sig.name}")
            for node in alive:
                if sig == signal.SIGKILL:
                    node.proc.kill_group()
                else:
                    node.proc.send(sig)
                if escalated:
                    node.failed = True
            self._wait_all(alive, self.suite.shutdown_timeout_s)
        for node in self.nodes:
            if not node.done:
                code = node.proc.poll()
                clean = code in (0, -signal.SIGINT)
                self._end(node, f"stopped, {describe_exit(code)}", failed=node.failed or not clean)

    def _dump_stacks(self, nodes: list[NodeState]) -> None:
        """Ask hung nodes for their Python stacks (SIGUSR1, see seafuse_ros.node.run_node)
        so the log says where they were stuck before SIGKILL erases the evidence. A program
        without that handler just ends on SIGUSR1, which is what SIGKILL would do next anyway."""
        for node in nodes:
            self.log(f"{node.spec.label} ignored SIGTERM: asking for its stacks (SIGUSR1) before SIGKILL")
            node.proc.send(signal.SIGUSR1)
        self._wait_all(nodes, STACK_DUMP_WAIT_S)

    def _wait_all(self, nodes: list[NodeState], timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and any(n.proc.running() for n in nodes):
            time.sleep(0.05)
            self._take_signals()  # a second Ctrl-C during shutdown kills everything now
        for node in nodes:
            node.proc.poll()  # joins the log reader so the last lines are out

    def _summary(self) -> int:
        failed = [n for n in self.nodes if n.failed]
        for node in self.nodes:
            status = "FAILED" if node.failed else "ok"
            self.log(f"  {node.spec.label:<12} {status:<6} respawns={node.respawns} {node.final}")
        code = 1 if failed else 0
        self.log(f"exit {code}" + (f": failed node(s) {', '.join(n.spec.label for n in failed)}" if failed else ""))
        return code
