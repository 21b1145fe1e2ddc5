"""Fault injection (issue 9): SIGKILL each of the four nodes in turn while the shipped harbor bag
plays in a loop through the whole suite (`seafuse launch`, process mode, respawn on).

For every kill: the launcher respawns the node (new pid, logged), the respawned process is up
again (its /diagnostics uptime restarts), and meanwhile each of the other three nodes kept
accepting inputs (its accepted counter on its main input grew). At the end the suite stops
cleanly with one respawn per node. The trainer's resume from its checkpoint after a SIGKILL is
tests/seafuse_recon/nodes/test_trainer_resume.py.

The bug this test found: with Fast DDS's shared-memory transport, SIGKILLing a camera subscriber
(after another node's kill and respawn) stopped the 230 kB /camera/image_raw samples for every
subscriber on the host, respawned ones included, while small topics kept flowing (5 of 8 runs).
The launcher now keeps its nodes off SHM (seafuse_ros/launcher/dds.py, docs/network.md); the
tests' LOCALHOST discovery becomes UDP on loopback for the launched nodes. About 30-50 s.
"""

from __future__ import annotations

import json
import os
import re
import signal
import threading
import time

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray

from tests.helpers import ROOT, spin_until
from tests.seafuse_ros.test_launch import LaunchProcess

HARBOR = ROOT / "bags" / "data" / "harbor"
# label -> (executable, node name, the input whose accepted counter shows it is working)
NODES = {
    "icp": ("icp_node", "icp_aligner", "/lidar/points"),
    "matcher": ("matcher_node", "cross_modal_matcher", "/camera/image_raw"),
    "detector": ("detector_node", "bev_detector", "/radar/points"),
    "recon": ("recon_trainer", "recon_trainer", "/camera/image_raw"),
}


class SuiteWatch:
    """Latest uptime and accepted-input count of each node, from /diagnostics."""

    def __init__(self, node) -> None:
        self.uptime: dict[str, float] = {}
        self.accepted: dict[str, int] = {}
        self.history: list[tuple[float, str, int]] = []  # (arrival, node, accepted)
        self.values: dict[str, dict[str, str]] = {}
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            name = status.name.rsplit("/", 1)[-1]
            label = next((k for k, (_, n, _) in NODES.items() if n == name), None)
            if label is None:
                continue
            values = {kv.key: kv.value for kv in status.values}
            self.values[label] = values
            self.uptime[label] = float(values.get("uptime_s", "nan"))
            self.accepted[label] = int(values.get(f"in {NODES[label][2]} accepted", 0))
            self.history.append((time.monotonic(), label, self.accepted[label]))

    def progressed(self, label: str, since: float) -> bool:
        """The node reported more accepted inputs after `since` than in its first report after it."""
        counts = [n for t, lbl, n in self.history if lbl == label and t >= since]
        return len(counts) >= 2 and max(counts) > counts[0]


def kill_and_check(label: str, launch: LaunchProcess, watch: SuiteWatch, executor) -> None:
    """SIGKILL `label`; it must come back under a new pid while the other three keep working."""
    pid = launch.pid_of(label)
    killed_at = time.monotonic()
    os.kill(pid, signal.SIGKILL)
    assert launch.pid_of(label, nth=2) != pid
    # Up again: a report from the new process (its uptime is shorter than the time since the kill).
    fresh = lambda: watch.uptime.get(label, 1e9) < time.monotonic() - killed_at  # noqa: E731
    assert spin_until(executor, fresh, 120.0), (label, watch.uptime, launch.output[-3000:])
    others = [other for other in NODES if other != label]
    worked = lambda: all(watch.progressed(other, killed_at) for other in others)  # noqa: E731
    assert spin_until(executor, worked, 60.0), f"{label}: {watch.accepted} {json.dumps(watch.values)}"
    assert f"{label} ended unexpectedly (killed by SIGKILL); respawn 1/3" in launch.output


def write_suite(tmp_path) -> str:
    config = ROOT / "ros_ws" / "config"
    nodes = {}
    for label, (exe, _, _) in NODES.items():
        params = {"node.diagnostics_period_s": 0.3}
        if label == "recon":
            params.update(output_dir=str(tmp_path / "recon"), resume=False)
        if label == "icp":
            params["sensors_file"] = str(HARBOR / "sensors.yaml")
        nodes[label] = {
            "executable": exe, "params_files": [{"path": str(config / f"{label}.yaml"), "optional": True}],
            "parameters": params, "respawn": True, "respawn_delay": 0.5, "max_respawns": 3,
        }  # fmt: skip
    path = tmp_path / "suite.yaml"
    suite = {"suite": "faults", "shutdown_timeout_s": 15.0, "env": {"OMP_NUM_THREADS": "1"}, "nodes": nodes}
    path.write_text(yaml.safe_dump(suite))
    return str(path)


@pytest.mark.skipif(not (HARBOR / "metadata.yaml").is_file(), reason="shipped harbor bag missing")
def test_sigkill_each_node_during_replay_respawns_it_while_the_others_keep_working(ros_node, tmp_path):
    from seafuse_bags.ros.player import BagPlayer

    node, executor = ros_node
    watch = SuiteWatch(node)
    launch = LaunchProcess(write_suite(tmp_path))
    inputs = ["/lidar/points", "/nav/odom", "/camera/image_raw", "/camera/camera_info", "/camera/pose",
              "/lidar/ambient", "/radar/points"]  # fmt: skip
    player = BagPlayer(str(HARBOR), loop=True, topics=inputs, context=node.context)
    playing = threading.Thread(target=player.run, daemon=True)
    try:
        assert spin_until(executor, lambda: set(watch.uptime) == set(NODES), 120.0), (watch.uptime, launch.output)
        playing.start()
        for label in NODES:
            kill_and_check(label, launch, watch, executor)
        # The last one respawned too, so now every node, each a respawned process, takes inputs.
        since = time.monotonic()
        all_working = lambda: all(watch.progressed(label, since) for label in NODES)  # noqa: E731
        assert spin_until(executor, all_working, 60.0), f"after the kills: {watch.accepted}"
    finally:
        player.stop()
        if playing.is_alive():
            playing.join(timeout=30)
        code = launch.stop(signal.SIGINT, timeout_s=90.0)
    out = launch.output
    assert code == 0, out[-3000:]
    for label in NODES:
        assert re.search(rf"{label} +ok +respawns=1 stopped, exit code 0", out), out[-3000:]
    assert "Traceback" not in out
