"""Interoperability: a subscriber that imports nothing from SeaFuse (plain rclpy + standard message
packages, run with the SeaFuse packages removed from its PYTHONPATH) receives the suite's standard
outputs. The suite is started with `seafuse launch` (all four nodes, process mode).

STANDARD_OUTPUTS lists the standard-typed outputs of docs/topics.md that need no input (checked
with the suite idle); the outputs made from sensor input are checked in
tests/test_interop_replay.py while a shipped bag is replayed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
import yaml

from tests.helpers import PYTHON
from tests.seafuse_ros.test_launch import LaunchProcess

NODE_NAMES = ["recon_trainer", "cross_modal_matcher", "bev_detector", "icp_aligner"]


# Only /diagnostics is published with no input; the outputs made from sensor input (every node's,
# the trainer's preview, cloud and mesh included) are checked in tests/test_interop_replay.py.
STANDARD_OUTPUTS = [
    pytest.param("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", id="/diagnostics"),
]

# The third-party subscriber: only rclpy and standard interface packages.
SUBSCRIBER = r"""
import argparse, importlib, json, sys, time
import rclpy
from rclpy.qos import QoSProfile, QoSReliabilityPolicy, QoSDurabilityPolicy, QoSHistoryPolicy

def summary(msg):
    out = {}
    header = getattr(msg, "header", None)
    if header is not None:
        out["frame_id"] = header.frame_id
    if hasattr(msg, "status"):
        out["names"] = sorted({s.hardware_id for s in msg.status})
    for key in ("width", "height", "encoding", "point_step"):
        if hasattr(msg, key):
            out[key] = getattr(msg, key)
    if hasattr(msg, "markers"):
        out["markers"] = len(msg.markers)
    if hasattr(msg, "points") and hasattr(msg, "ns"):  # visualization_msgs/Marker
        out["points"], out["marker_type"] = len(msg.points), msg.type
    return out

parser = argparse.ArgumentParser()
parser.add_argument("--topic", nargs=2, action="append", metavar=("NAME", "TYPE"), required=True)
parser.add_argument("--diag-names", default="")
parser.add_argument("--timeout", type=float, default=30.0)
# A lossy-link measurement: keep counting this long (s) after start, and keep these topics best effort.
parser.add_argument("--min-time", type=float, default=0.0)
parser.add_argument("--best-effort", action="append", default=[], metavar="NAME")
args = parser.parse_args()
try:
    import seafuse_msgs  # noqa: F401
    sys.exit("seafuse_msgs is importable: this is not a third-party subscriber")
except ModuleNotFoundError:
    pass
rclpy.init()
node = rclpy.create_node("third_party_subscriber")
got, subscribed, stamps = {}, {}, {}

# Best effort + volatile matches both reliable and sensor-data publishers, so every topic starts
# with it (with a Fast DDS discovery server a client learns a topic's publishers only once it has
# an endpoint on that topic). Once all publishers are known to be reliable the subscription is
# remade reliable, as `ros2 topic echo` and rosbag2 adapt their QoS: a large reliable message (the
# trainer's mesh, ~1.4 MB) is only repaired (NACKed fragments resent) for a reliable subscriber,
# and best effort loses it whole.
def subscribe(name, type_name, reliable):
    qos = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=10, durability=QoSDurabilityPolicy.VOLATILE,
                     reliability=QoSReliabilityPolicy.RELIABLE if reliable else QoSReliabilityPolicy.BEST_EFFORT)
    package, kind, cls = type_name.split("/")
    msg_type = getattr(importlib.import_module(f"{package}.{kind}"), cls)
    def callback(msg, name=name, type_name=type_name):
        entry = got.setdefault(name, {"type": type_name, "count": 0, "names": []})
        entry["count"] += 1
        info = summary(msg)
        entry["names"] = sorted(set(entry["names"]) | set(info.pop("names", [])))
        entry.update(info)
        markers = getattr(msg, "markers", None)
        header = getattr(msg, "header", None) or (markers[0].header if markers else None)
        if header is not None:  # distinct stamps: a re-made subscription may repeat one
            stamps.setdefault(name, set()).add((header.stamp.sec, header.stamp.nanosec))
            entry["stamps"] = len(stamps[name])
    if name in subscribed:
        node.destroy_subscription(subscribed[name][0])
    subscribed[name] = (node.create_subscription(msg_type, name, callback, qos), reliable)

def adapt(name, type_name):
    publishers = node.get_publishers_info_by_topic(name)
    reliable = name not in args.best_effort and bool(publishers) and all(
        p.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE for p in publishers)
    if name not in subscribed or (reliable and not subscribed[name][1]):
        subscribe(name, type_name, reliable)

wanted_names = set(filter(None, args.diag_names.split(",")))
def done():
    if len(got) < len(args.topic):
        return False
    return not wanted_names or wanted_names <= set(got.get("/diagnostics", {}).get("names", []))
start = time.monotonic()
deadline = start + max(args.timeout, args.min_time)
while time.monotonic() < deadline and (not done() or time.monotonic() < start + args.min_time):
    for name, type_name in args.topic:
        adapt(name, type_name)
    rclpy.spin_once(node, timeout_sec=0.1)
leaked = sorted(m for m in sys.modules if m.startswith("seafuse"))
print(json.dumps({"received": got, "complete": done(), "seafuse_modules": leaked}))
node.destroy_node()
rclpy.shutdown()
sys.exit(0 if done() and not leaked else 1)
"""


def third_party_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """This environment minus every SeaFuse path: the subscriber cannot import SeaFuse at all."""
    env = dict(os.environ, **(extra or {}))
    keep = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p and "/ros_ws/" not in p]
    env["PYTHONPATH"] = os.pathsep.join(keep)
    return env


def start_subscriber(tmp_path, topics, *, diag_names=(), timeout_s=90.0) -> subprocess.Popen:
    """Start SUBSCRIBER outside the repo in a SeaFuse-free environment."""
    script = tmp_path / "third_party_subscriber.py"
    script.write_text(SUBSCRIBER)
    command = [PYTHON, str(script), "--timeout", str(timeout_s), "--diag-names", ",".join(diag_names)]
    for topic, msg_type in topics:
        command += ["--topic", topic, msg_type]
    return subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=third_party_env()
    )


def subscriber_report(proc: subprocess.Popen, timeout_s: float = 330.0) -> dict:
    """Wait for the subscriber; its JSON report (asserts it received everything)."""
    out, err = proc.communicate(timeout=timeout_s)
    lines = [line for line in out.splitlines() if line.startswith("{")]
    assert proc.returncode == 0 and lines, f"subscriber failed ({proc.returncode}):\n{out}\n{err}"
    return json.loads(lines[-1])


def run_subscriber(tmp_path, topics, *, diag_names=(), timeout_s=90.0) -> dict:
    return subscriber_report(start_subscriber(tmp_path, topics, diag_names=diag_names, timeout_s=timeout_s))


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    """All four nodes, started by `seafuse launch`, for the whole module."""
    path = tmp_path_factory.mktemp("interop") / "suite.yaml"
    fast = {"node.diagnostics_period_s": 0.2}
    executables = {"recon": "recon_trainer", "matcher": "matcher_node", "detector": "detector_node", "icp": "icp_node"}
    nodes = {label: {"executable": exe, "parameters": fast} for label, exe in executables.items()}
    nodes["recon"]["parameters"] = {**fast, "resume": False}  # not another run's checkpoint
    path.write_text(yaml.safe_dump({"suite": "interop", "nodes": nodes}))
    launch = LaunchProcess(str(path))
    launch.wait_for(r"\[launch\] icp started")
    yield launch
    code = launch.stop()
    assert code == 0, launch.output


@pytest.mark.parametrize("topic, msg_type", STANDARD_OUTPUTS)
def test_third_party_subscriber_receives_standard_output(suite, tmp_path, topic, msg_type):
    names = NODE_NAMES if topic == "/diagnostics" else ()
    report = run_subscriber(tmp_path, [(topic, msg_type)], diag_names=names)
    entry = report["received"][topic]
    assert entry["type"] == msg_type and entry["count"] >= 1
    if names:
        assert set(NODE_NAMES) <= set(entry["names"]), entry
    assert report["seafuse_modules"] == []


def test_subscriber_environment_really_excludes_seafuse(tmp_path):
    code = "import importlib.util, sys; sys.exit(int(importlib.util.find_spec('seafuse_bags') is not None))"
    proc = subprocess.run([PYTHON, "-c", code], cwd=tmp_path, env=third_party_env(), timeout=60)
    assert proc.returncode == 0, "seafuse_bags is importable in the third-party environment"
    assert sys.executable == PYTHON
