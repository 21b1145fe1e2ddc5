"""`seafuse launch` in process mode: real node executables over DDS, respawn, ordered shutdown,
log prefixes and exit codes. The helpers here are shared by the other test_launch*.py files."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray

from seafuse_ros.node import TEARDOWN_TIMEOUT_S
from tests.helpers import PYTHON, ROOT, spin_until, start_process

# Above the nodes' own bound on a hung middleware teardown (ros/node.py): a real node that hits that
# rare hang (seen in CI: destroy_node after a respawn) still ends by itself, with its exit code, before
# the launcher escalates to SIGTERM and marks it failed. Only a hang costs the wait.
SHUTDOWN_TIMEOUT_S = TEARDOWN_TIMEOUT_S + 4.0


def write_suite(tmp_path: Path, nodes: dict, **top) -> Path:
    path = tmp_path / "suite.yaml"
    path.write_text(yaml.safe_dump({"suite": "test", "shutdown_timeout_s": SHUTDOWN_TIMEOUT_S, **top, "nodes": nodes}))
    return path


def python_node(code: str, **extra) -> dict:
    """A suite entry running a tiny Python program (no DDS) to exercise the process manager."""
    return {"executable": PYTHON, "arguments": ["-c", code], **extra}


class LaunchProcess:
    """`seafuse launch ...` as a child process; its output lines are collected in a thread."""

    def __init__(self, *args: str) -> None:
        self.proc: subprocess.Popen = start_process([PYTHON, "-m", "seafuse_ros.cli", "launch", *args])
        self.lines: list[str] = []
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._pump, daemon=True)
        self._reader.start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            with self._lock:
                self.lines.append(line.rstrip("\n"))

    @property
    def output(self) -> str:
        with self._lock:
            return "\n".join(self.lines)

    def wait_for(self, pattern: str, timeout_s: float = 60.0, *, count: int = 1) -> list[re.Match]:
        """Wait until `pattern` matched `count` lines; returns the matches (AssertionError on timeout)."""
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while True:
            with self._lock:
                found = [m for m in map(regex.search, self.lines) if m]
            if len(found) >= count:
                return found
            if time.monotonic() > deadline or (self.proc.poll() is not None and not self._reader.is_alive()):
                raise AssertionError(f"no {count} line(s) matching {pattern!r} in launcher output:\n{self.output}")
            time.sleep(0.05)

    def pid_of(self, label: str, *, nth: int = 1) -> int:
        pattern = rf"\[launch\] {label} (started|respawned \(\d+\)), pid (\d+)"
        return int(self.wait_for(pattern, count=nth)[nth - 1].group(2))

    def stop(self, sig: int | None = signal.SIGINT, timeout_s: float = 60.0) -> int:
        """Signal the launcher (sig=None: don't) and wait for it to end; returns its exit code."""
        if sig is not None and self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            # The launcher registers faulthandler on SIGUSR1: its stacks say where it hung.
            self.proc.send_signal(signal.SIGUSR1)
            time.sleep(2.0)
            self.proc.kill()
            self.proc.wait()
            self._reader.join(timeout=5.0)
            raise AssertionError(
                f"launcher still running {timeout_s:g} s after {sig!r}:\n{self.output[-12000:]}"
            ) from None
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
        self._reader.join(timeout=5.0)
        return code


# The first lines of a program that stands in for a node deaf to the launcher's SIGINT and SIGTERM.
IGNORE_STOP_SIGNALS = (
    "import signal, time\nfor s in (signal.SIGINT, signal.SIGTERM): signal.signal(s, signal.SIG_IGN)\n"
)


def process_gone(pid: int) -> bool:
    return not Path(f"/proc/{pid}").exists()


# -- real nodes over DDS ---------------------------------------------------------------------------
def test_launcher_runs_nodes_respawns_killed_one_and_stops_all_on_ctrl_c(ros_node, tmp_path):
    node, executor = ros_node
    arrivals: list[tuple[float, str, float]] = []

    def uptime(status) -> float:
        return next((float(kv.value) for kv in status.values if kv.key == "uptime_s"), float("inf"))

    # (arrival time, node, uptime): samples of the killed process can still sit in the reader
    # queue after the respawn, so "published after the respawn" is judged by the sender's uptime.
    node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: arrivals.extend((time.monotonic(), s.hardware_id, uptime(s)) for s in m.status),
        10,
    )
    fast = {"node.diagnostics_period_s": 0.2}
    suite = write_suite(
        tmp_path,
        {
            "icp": {"executable": "icp_node", "parameters": fast, "respawn": True, "respawn_delay": 0.5},
            "matcher": {"executable": "matcher_node", "parameters": fast},
        },
    )
    launch = LaunchProcess(str(suite))
    try:
        seen = lambda name, after=0.0: any(n == name and t > after for t, n, _ in arrivals)  # noqa: E731
        started_after = lambda name, after: any(n == name and t - up >= after - 0.5 for t, n, up in arrivals)  # noqa: E731
        assert spin_until(executor, lambda: seen("icp_aligner") and seen("cross_modal_matcher"), 90.0), launch.output
        icp_pid, matcher_pid = launch.pid_of("icp"), launch.pid_of("matcher")

        os.kill(icp_pid, signal.SIGKILL)
        killed_at = time.monotonic()
        new_pid = launch.pid_of("icp", nth=2)
        respawned_at = time.monotonic()
        assert new_pid != icp_pid
        assert "icp ended unexpectedly (killed by SIGKILL); respawn 1/5" in launch.output
        # The respawned icp publishes again; the matcher never stopped publishing meanwhile.
        assert spin_until(executor, lambda: started_after("icp_aligner", respawned_at), 90.0), launch.output
        assert seen("cross_modal_matcher", after=killed_at)
        assert launch.pid_of("matcher") == matcher_pid and not process_gone(matcher_pid)
        assert "matcher ended" not in launch.output
    finally:
        code = launch.stop(signal.SIGINT)
    out = launch.output
    assert code == 0, out
    assert re.search(r"icp +ok +respawns=1 stopped, exit code 0", out), out
    assert re.search(r"matcher +ok +respawns=0 stopped, exit code 0", out), out
    assert "Traceback" not in out
    assert process_gone(new_pid) and process_gone(matcher_pid)


def test_invalid_node_parameters_are_prefixed_not_respawned_and_fail_the_run(tmp_path):
    suite = write_suite(
        tmp_path,
        {
            "good": {"executable": "icp_node"},
            "bad": {"executable": "recon_trainer", "parameters": {"node.diagnostics_period_s": -1.0}, "respawn": True},
        },
    )
    launch = LaunchProcess(str(suite))
    try:
        launch.wait_for(r"^\[bad\] \[recon_trainer\] invalid parameters: node.diagnostics_period_s must be > 0")
        launch.wait_for(r"bad ended: exit code 2 \(invalid parameters: not respawned\)")
        assert launch.proc.poll() is None, "the launcher must keep the other node running"
    finally:
        code = launch.stop(signal.SIGTERM)
    assert code == 1, launch.output
    assert re.search(r"good +ok .*stopped, exit code 0", launch.output), launch.output
    assert "exit 1: failed node(s) bad" in launch.output


# -- process manager behaviour with tiny programs (no DDS) -----------------------------------------
def test_crash_loop_stops_after_max_respawns_and_exits_1(tmp_path):
    crash = "print('hello', flush=True); raise SystemExit(3)"
    suite = write_suite(tmp_path, {"crasher": python_node(crash, respawn=True, respawn_delay=0.1, max_respawns=2)})
    launch = LaunchProcess(str(suite), "--log-dir", str(tmp_path / "logs"))
    code = launch.stop(None, timeout_s=30.0)  # it ends by itself once no node is left
    out = launch.output
    assert code == 1, out
    assert out.count("[crasher] hello") == 3, out  # first start + 2 respawns
    assert "crasher ended: exit code 3 (no respawn left)" in out
    assert (tmp_path / "logs" / "crasher.log").read_text().count("hello") == 3


def test_node_ignoring_sigint_is_escalated_to_sigterm(tmp_path):
    stubborn = (
        "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); print('ready', flush=True); time.sleep(60)"
    )
    suite = write_suite(tmp_path, {"stubborn": python_node(stubborn)}, shutdown_timeout_s=0.5)
    launch = LaunchProcess(str(suite))
    launch.wait_for(r"^\[stubborn\] ready")
    code = launch.stop(signal.SIGINT)
    assert code == 1, launch.output
    assert "stubborn still running: sending SIGTERM" in launch.output
    assert re.search(r"stubborn +FAILED .*killed by SIGTERM", launch.output)


def test_hung_node_dumps_its_stacks_before_sigkill(tmp_path):
    # Ignores SIGINT and SIGTERM like a node stuck in native code; registers the same SIGUSR1
    # stack dump as seafuse_ros.node.run_node.
    hung = (
        IGNORE_STOP_SIGNALS + "import faulthandler\n"
        "faulthandler.register(signal.SIGUSR1, all_threads=True)\n"
        "def stuck_in_shutdown():\n    time.sleep(60)\n"
        "print('ready', flush=True); stuck_in_shutdown()"
    )
    suite = write_suite(tmp_path, {"hung": python_node(hung)}, shutdown_timeout_s=0.5)
    launch = LaunchProcess(str(suite))
    launch.wait_for(r"^\[hung\] ready")
    code = launch.stop(signal.SIGINT)
    out = launch.output
    assert code == 1, out
    asked = out.index("hung ignored SIGTERM: asking for its stacks (SIGUSR1) before SIGKILL")
    assert asked < out.index("sending SIGKILL"), out
    assert re.search(r"\[hung\] .*line \d+ in stuck_in_shutdown", out), out
    assert re.search(r"hung +FAILED .*killed by SIGKILL", out), out


def test_second_ctrl_c_during_shutdown_kills_every_node_now(tmp_path):
    deaf = IGNORE_STOP_SIGNALS + "print('ready', flush=True); time.sleep(120)"
    suite = write_suite(tmp_path, {"deaf": python_node(deaf)}, shutdown_timeout_s=60.0)
    launch = LaunchProcess(str(suite))
    launch.wait_for(r"^\[deaf\] ready")
    launch.proc.send_signal(signal.SIGINT)
    launch.wait_for(r"shutting down \(received SIGINT\)", 10.0)
    second_at = time.monotonic()
    code = launch.stop(signal.SIGINT, timeout_s=20.0)  # the budget without the second Ctrl-C: 60 s per step
    out = launch.output
    assert time.monotonic() - second_at < 20.0 and code == 1, out
    assert "SIGINT again: killing all nodes now" in out, out
    assert re.search(r"deaf +FAILED .*killed by SIGKILL", out), out


def test_launcher_prints_its_own_stacks_on_sigusr1(tmp_path):
    suite = write_suite(tmp_path, {"sleeper": python_node("import time; print('up', flush=True); time.sleep(60)")})
    launch = LaunchProcess(str(suite))
    launch.wait_for(r"^\[sleeper\] up")
    launch.proc.send_signal(signal.SIGUSR1)
    launch.wait_for(r'File ".*manager\.py", line \d+ in run', 10.0)
    assert launch.proc.poll() is None  # a stack dump, not an exit
    assert launch.stop(signal.SIGINT) == 0, launch.output


def test_required_node_ending_shuts_the_suite_down(tmp_path):
    sleeper = (
        "import time\ntry:\n    print('up', flush=True); time.sleep(60)\nexcept KeyboardInterrupt:\n    print('bye')"
    )
    quitter = "import time; time.sleep(0.5); raise SystemExit(0)"
    suite = write_suite(tmp_path, {"sleeper": python_node(sleeper), "main": python_node(quitter, required=True)})
    launch = LaunchProcess(str(suite))
    code = launch.stop(None, timeout_s=30.0)
    out = launch.output
    assert code == 0, out  # main exited 0 and sleeper stopped cleanly on SIGINT
    assert "shutting down (required node main ended)" in out
    assert "[sleeper] bye" in out
    assert re.search(r"sleeper +ok .*stopped, exit code 0", out), out


def test_nice_node_runs_with_lower_priority_in_every_thread_under_its_own_pid(tmp_path):
    probe = (
        "import os, threading\n"
        "def report(what):\n"
        "    print(what, os.getpid(), os.getpriority(os.PRIO_PROCESS, threading.get_native_id()), flush=True)\n"
        "t = threading.Thread(target=report, args=('thread',)); t.start(); t.join()\n"
        "report('main')\n"
    )
    suite = write_suite(tmp_path, {"trainer": python_node(probe, nice=7), "plain": python_node(probe)})
    launch = LaunchProcess(str(suite))
    code = launch.stop(None, timeout_s=30.0)
    out = launch.output
    assert code == 0, out
    base = os.getpriority(os.PRIO_PROCESS, 0)
    found = {(label, what): (int(pid), int(nice)) for label, what, pid, nice in
             re.findall(r"\[(trainer|plain)\] (thread|main) (\d+) (-?\d+)", out)}  # fmt: skip
    assert len(found) == 4, out
    for what in ("main", "thread"):
        assert found[("trainer", what)][1] == min(base + 7, 19), out
        assert found[("plain", what)][1] == base, out
    # `nice` execs the node: the pid the launcher signals and respawns is the node itself.
    assert found[("trainer", "main")][0] == launch.pid_of("trainer"), out


@pytest.mark.parametrize("dds_profile, shm_expected", [("auto", False), ("none", True)])
def test_launched_nodes_stay_off_shared_memory_unless_the_suite_says_none(tmp_path, dds_profile, shm_expected):
    """A real rclpy participant under the launcher: with `dds_profile: auto` it opens no Fast DDS
    shared-memory file (the transport that stalls after a SIGKILLed subscriber, launcher/dds.py);
    with `none` it does, which shows the probe sees SHM when it is there."""
    probe = (
        "import os, time, rclpy\n"
        "rclpy.init(); node = rclpy.create_node('shm_probe'); time.sleep(1.0)\n"
        "shm = []\n"
        "for fd in os.listdir('/proc/self/fd'):\n"
        "    try: shm += [os.readlink(f'/proc/self/fd/{fd}')]\n"
        "    except OSError: pass  # the descriptor listdir itself used\n"
        "shm = [link for link in shm if link.startswith('/dev/shm/fastrtps')]\n"
        "print('SHM', len(shm), os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE'), flush=True)\n"
        "node.destroy_node(); rclpy.try_shutdown()\n"
    )
    suite = write_suite(tmp_path, {"probe": python_node(probe)}, dds_profile=dds_profile)
    launch = LaunchProcess(str(suite))
    code = launch.stop(None, timeout_s=60.0)
    out = launch.output
    assert code == 0, out
    shm_files, scope = re.search(r"\[probe\] SHM (\d+) (\S+)", out).groups()
    assert (int(shm_files) > 0) == shm_expected, out
    if dds_profile == "auto":  # the tests run with LOCALHOST discovery (conftest): replaced, not dropped
        assert scope == "SYSTEM_DEFAULT" and "UDP on loopback, no SHM" in out, out


# -- a shipped suite with the real nodes -----------------------------------------------------------
# Process mode with all four real nodes is covered by tests/test_interop.py's suite fixture; here the
# USV suite's four real nodes (detector, icp, matcher, recon) share one process and one executor.
@pytest.mark.parametrize("mode", [["--single-process"]], ids=["single_process"])
@pytest.mark.parametrize("name", ["suite_usv.yaml"])
def test_shipped_suite_starts_all_nodes_and_stops_cleanly(ros_node, name, mode):
    from seafuse_ros.launcher.command import import_node_class
    from seafuse_ros.launcher.suite import load_suite

    node, executor = ros_node
    suite = load_suite(ROOT / "ros_ws" / "config" / name)
    expected = {import_node_class(spec.node_class).NODE_NAME for spec in suite.nodes}
    seen: set[str] = set()
    node.create_subscription(
        DiagnosticArray, "/diagnostics", lambda m: seen.update(s.hardware_id for s in m.status), 10
    )
    launch = LaunchProcess(suite.source, *mode)
    try:
        # Stop waiting as soon as a node (or the single process) has ended: that is the failure.
        trouble = lambda: launch.proc.poll() is not None or "ended unexpectedly" in launch.output  # noqa: E731
        spin_until(executor, lambda: expected <= seen or trouble(), 120.0)
        assert expected <= seen and not trouble(), (sorted(seen), launch.output)
    finally:
        code = launch.stop(signal.SIGINT, timeout_s=90.0)
    assert code == 0, launch.output
    assert "Traceback" not in launch.output
