"""Across machines: a node in one network namespace ("boat"), a third-party subscriber in another
("shore"), joined only by a veth pair this test creates (10.250.0.1/24 <-> 10.250.0.2/24, no other
interface or route, so no traffic can reach any other address). Fast DDS is limited to UDPv4 so the
messages really cross the veth (no shared-memory shortcut), and the veth packet counters prove it.

Discovery set-ups from docs/network.md: SUBNET multicast, static unicast peers, a Fast DDS
discovery server, a Fast DDS XML profile; plus the negative control that LOCALHOST-only discovery
does not cross.

A lossy radio link: 1 %, 5 % and 20 % packet loss on both ends of the veth (`tc qdisc ... netem`,
skipped with the reason where the kernel offers no netem). A boat publisher sends small (odometry,
boxes, diagnostics) and large (a preview image, a cloud) messages with the QoS the suite's
nodes publish them with; the shore subscriber takes the small ones reliable and the large ones best
effort (docs/network.md) and counts what arrives.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
import shutil
import signal
import subprocess

import pytest

from seafuse_ros.launcher.dds import PROFILE_VARS
from tests.helpers import PYTHON
from tests.test_interop import SUBSCRIBER, third_party_env

BOAT_IP, SHORE_IP = "10.250.0.1", "10.250.0.2"
# The Fast DDS profile of docs/network.md: UDPv4 only, datagrams below a radio MTU, unicast peer,
# lease long enough to ride out short radio drop-outs.
LINK_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>radio_udp</transport_id>
      <type>UDPv4</type>
      <maxMessageSize>1400</maxMessageSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="seafuse_link" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>radio_udp</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <initialPeersList><locator><udpv4><address>{peer}</address></udpv4></locator></initialPeersList>
        <discovery_config>
          <leaseDuration><sec>30</sec></leaseDuration>
          <leaseAnnouncement><sec>5</sec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
"""
_counter = itertools.count()
# The boat side of the lossy-link test: publishes each topic of --spec at its rate for --window s once
# the shore has subscribed everything, header.stamp.sec numbering the messages, and prints what it sent.
PUBLISHER = r"""
import argparse, importlib, json, sys, time
import rclpy
from rclpy.serialization import serialize_message
from rclpy.qos import QoSProfile, QoSReliabilityPolicy, QoSDurabilityPolicy, QoSHistoryPolicy

def message(type_name, size):
    package, kind, cls = type_name.split("/")
    msg = getattr(importlib.import_module(f"{package}.{kind}"), cls)()
    if cls == "MarkerArray":  # the detector's boxes: a cube and a text label per box
        from visualization_msgs.msg import Marker
        msg.markers = [Marker(ns="boxes", id=i, type=Marker.CUBE if i % 2 == 0 else Marker.TEXT_VIEW_FACING,
                              text="" if i % 2 == 0 else "boat 0.87") for i in range(2 * size)]
    elif cls == "DiagnosticArray":
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
        values = [KeyValue(key=f"in /topic{i} latency_ms.p95", value="12.34") for i in range(size)]
        msg.status = [DiagnosticStatus(name="seafuse: /boat", hardware_id="boat", values=values)]
    elif cls == "Image":
        msg.width, msg.height, msg.encoding, msg.step = size, size * 3 // 4, "rgb8", 3 * size
        msg.data = bytes(3 * size * (size * 3 // 4))
    elif cls == "PointCloud2":
        from sensor_msgs.msg import PointField
        msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, n in enumerate("xyzi")]
        msg.height, msg.width, msg.point_step, msg.row_step, msg.is_dense = 1, size, 16, 16 * size, True
        msg.data = bytes(16 * size)
    return msg

parser = argparse.ArgumentParser()
parser.add_argument("--spec", required=True)
parser.add_argument("--window", type=float, required=True)
parser.add_argument("--settle", type=float, default=3.0)
parser.add_argument("--linger", type=float, default=5.0)
parser.add_argument("--match-timeout", type=float, default=60.0)
args = parser.parse_args()
rclpy.init()
node = rclpy.create_node("boat_publisher")
pubs = []
for t in json.loads(args.spec):
    qos = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=t["depth"], durability=QoSDurabilityPolicy.VOLATILE,
                     reliability=QoSReliabilityPolicy.RELIABLE if t["reliable"] else QoSReliabilityPolicy.BEST_EFFORT)
    msg = message(t["type"], t["size"])
    pubs.append((t, node.create_publisher(type(msg), t["topic"], qos), msg))
deadline = time.monotonic() + args.match_timeout
while any(pub.get_subscription_count() == 0 for _, pub, _ in pubs):
    if time.monotonic() > deadline:
        sys.exit("the shore did not subscribe every topic")
    rclpy.spin_once(node, timeout_sec=0.1)
time.sleep(args.settle)  # the shore remakes subscriptions reliable once it knows the publishers
sent = {t["topic"]: 0 for t, _, _ in pubs}
start = time.monotonic()
due = {t["topic"]: start for t, _, _ in pubs}
while time.monotonic() < start + args.window:
    for t, pub, msg in pubs:
        if time.monotonic() >= due[t["topic"]]:
            sent[t["topic"]] += 1
            for header in [m.header for m in msg.markers] if hasattr(msg, "markers") else [msg.header]:
                header.stamp.sec = sent[t["topic"]]
            pub.publish(msg)
            due[t["topic"]] += 1.0 / t["rate_hz"]
    time.sleep(0.002)
time.sleep(args.linger)  # reliable repairs of the last messages
print(json.dumps({"sent": sent, "bytes": {t["topic"]: len(serialize_message(m)) for t, _, m in pubs}}))
node.destroy_node()
rclpy.shutdown()
"""


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check, timeout=30)


class VethLink:
    """Two network namespaces joined by a veth pair; removed (with the veth) by close()."""

    def __init__(self) -> None:
        tag = f"{os.getpid() % 100000}{next(_counter)}"
        self.ns = {"boat": f"sf-boat-{tag}", "shore": f"sf-shore-{tag}"}
        self.dev = {"boat": f"sfb{tag}"[:15], "shore": f"sfs{tag}"[:15]}
        self.addr = {"boat": BOAT_IP, "shore": SHORE_IP}
        self.created: list[str] = []

    def create(self, *, multicast: bool) -> None:
        for side in ("boat", "shore"):
            ip("netns", "add", self.ns[side])
            self.created.append(self.ns[side])
        ip("link", "add", self.dev["boat"], "type", "veth", "peer", "name", self.dev["shore"])
        for side in ("boat", "shore"):
            ns, dev = self.ns[side], self.dev[side]
            ip("link", "set", dev, "netns", ns)
            ip("-n", ns, "addr", "add", f"{self.addr[side]}/24", "dev", dev)
            ip("-n", ns, "link", "set", dev, "up", "multicast", "on" if multicast else "off")
            ip("-n", ns, "link", "set", "lo", "up")
            if multicast:  # no default route in the namespace: multicast needs its own
                ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)

    def rx_packets(self, side: str) -> int:
        out = ip("-j", "-s", "-n", self.ns[side], "link", "show", "dev", self.dev[side]).stdout
        return int(json.loads(out)[0]["stats64"]["rx"]["packets"])

    def exec_prefix(self, side: str) -> list[str]:
        return ["ip", "netns", "exec", self.ns[side]]

    def set_loss(self, percent: float) -> str:
        """Drop `percent` % of the packets leaving either end (netem); the error text, "" when applied."""
        if shutil.which("tc") is None:
            return "iproute2 `tc` is not installed"
        for side in ("boat", "shore"):
            command = [*self.exec_prefix(side), "tc", "qdisc", "add", "dev", self.dev[side], "root", "netem"]
            result = subprocess.run([*command, "loss", f"{percent}%"], capture_output=True, text=True, timeout=30)
            if result.returncode != 0:
                return f"`tc qdisc add ... netem` failed: {(result.stderr or result.stdout).strip()}"
        return ""

    def close(self) -> None:
        for ns in reversed(self.created):
            ip("netns", "del", ns, check=False)
        self.created.clear()


@pytest.fixture
def link():
    if shutil.which("ip") is None:
        pytest.skip("iproute2 `ip` is not installed")
    probe = VethLink()
    result = ip("netns", "add", probe.ns["boat"], check=False)
    if result.returncode != 0:
        pytest.skip(f"`ip netns add` is not permitted here: {result.stderr.strip()}")
    ip("netns", "del", probe.ns["boat"], check=False)
    veth = VethLink()
    try:
        yield veth
    finally:
        veth.close()


def dds_env(discovery: str, *, peer: str = "", shore: bool = False, profile_dir=None) -> dict[str, str]:
    """The DDS environment of one side; the shore side also loses every SeaFuse path."""
    env = dict(os.environ, FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
    env = third_party_env(env) if shore else env
    for key in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER"):
        env.pop(key, None)
    if discovery == "subnet":
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    elif discovery == "static_peers":
        env |= {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": peer}
    elif discovery == "discovery_server":
        env["ROS_DISCOVERY_SERVER"] = f"{BOAT_IP}:11811"
    elif discovery == "xml_profile":
        profile = profile_dir / f"link_{'shore' if shore else 'boat'}.xml"
        profile.write_text(LINK_PROFILE.format(peer=peer))
        del env["FASTDDS_BUILTIN_TRANSPORTS"]  # the profile chooses the transports itself
        # SYSTEM_DEFAULT: rmw_fastrtps leaves discovery to the XML profile.
        # Fast DDS 2.x (Jazzy) reads FASTRTPS_DEFAULT_PROFILES_FILE, 3.x FASTDDS_DEFAULT_PROFILES_FILE.
        env |= {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT"}
        env |= {name: str(profile) for name in PROFILE_VARS}
    else:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def start_in(link: VethLink, side: str, command: list[str], env: dict[str, str]) -> subprocess.Popen:
    return subprocess.Popen(
        [*link.exec_prefix(side), *command],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        start_new_session=True,  # own group: wrappers (fastdds -> python -> server) are stopped together
    )


def stop(proc: subprocess.Popen) -> str:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
    return out


def subscribe_from_shore(
    link: VethLink,
    env: dict[str, str],
    tmp_path,
    timeout_s: float,
    *,
    topics: tuple[tuple[str, str], ...] = (("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),),
    diag_names: str = "icp_aligner",
    extra: tuple[str, ...] = (),
) -> tuple[int, dict]:
    """Run test_interop's third-party SUBSCRIBER on the shore: (exit code, its JSON report)."""
    script = tmp_path / "third_party_subscriber.py"
    script.write_text(SUBSCRIBER)
    command = [PYTHON, str(script), "--timeout", str(timeout_s), "--diag-names", diag_names, *extra]
    for topic, msg_type in topics:
        command += ["--topic", topic, msg_type]
    proc = subprocess.run(
        [*link.exec_prefix("shore"), *command],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=max(120.0, timeout_s + 60.0),
    )
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    assert lines, f"subscriber printed no report:\n{proc.stdout}\n{proc.stderr}"
    return proc.returncode, json.loads(lines[-1])


@pytest.mark.parametrize("discovery", ["subnet", "static_peers", "discovery_server", "xml_profile"])
def test_node_on_boat_reaches_subscriber_on_shore(link, tmp_path, discovery):
    link.create(multicast=discovery == "subnet")
    boat_env = dds_env(discovery, peer=SHORE_IP, profile_dir=tmp_path)
    shore_env = dds_env(discovery, peer=BOAT_IP, shore=True, profile_dir=tmp_path)
    started = []
    try:
        if discovery == "discovery_server":
            server = ["fastdds", "discovery", "-i", "0", "-l", BOAT_IP, "-p", "11811"]
            started.append(start_in(link, "boat", server, boat_env))
        node_cmd = [shutil.which("icp_node"), "--ros-args", "-p", "node.diagnostics_period_s:=0.2"]
        started.append(start_in(link, "boat", node_cmd, boat_env))
        before = link.rx_packets("shore")
        code, report = subscribe_from_shore(link, shore_env, tmp_path, timeout_s=60.0)
        received = link.rx_packets("shore") - before
    finally:
        outputs = [stop(proc) for proc in reversed(started)]
    assert code == 0, (report, outputs)
    entry = report["received"]["/diagnostics"]
    assert "icp_aligner" in entry["names"] and entry["count"] >= 1
    assert received > 0, "no packet crossed the veth"
    assert started[-1].returncode == 0, outputs


def test_localhost_only_discovery_does_not_cross(link, tmp_path):
    link.create(multicast=True)
    node_cmd = [shutil.which("icp_node"), "--ros-args", "-p", "node.diagnostics_period_s:=0.2"]
    node = start_in(link, "boat", node_cmd, dds_env("localhost"))
    try:
        code, report = subscribe_from_shore(link, dds_env("localhost", shore=True), tmp_path, timeout_s=6.0)
    finally:
        stop(node)
    assert code == 1 and report["received"] == {}, report


# Small state topics, then large sensor-like ones, each with the QoS (reliable, keep-last depth) the
# suite's node publishes it with and a rate of the shipped bags / the suite's diagnostics period.
LOSSY_TOPICS = [
    {"topic": "/icp/odom", "type": "nav_msgs/msg/Odometry", "depth": 10, "rate_hz": 5.0, "size": 0},
    {"topic": "/detector/markers", "type": "visualization_msgs/msg/MarkerArray", "depth": 10, "rate_hz": 5.0,
     "size": 5},
    {"topic": "/diagnostics", "type": "diagnostic_msgs/msg/DiagnosticArray", "depth": 10, "rate_hz": 1.0, "size": 30},
    {"topic": "/recon/preview/image", "type": "sensor_msgs/msg/Image", "depth": 2, "rate_hz": 5.0, "size": 160,
     "large": True},
    {"topic": "/icp/registered_scan", "type": "sensor_msgs/msg/PointCloud2", "depth": 5, "rate_hz": 5.0, "size": 2000,
     "large": True},
]  # fmt: skip
LOSSY_WINDOW_S, LOSSY_SETTLE_S, LOSSY_LINGER_S, LOSSY_MATCH_S = 12.0, 3.0, 3.0, 15.0
# Reliable small topics: once KEEP_LAST 10 is full (10 messages), Fast DDS piggybacks a heartbeat
# on every sample, so a loss is NACKed and resent within a sample or two, long before it leaves the
# history. Not measured on the development machine (no netem there): first figures, to be checked.
SMALL_MIN_DELIVERED = {1: 0.99, 5: 0.99, 20: 0.95}
FRAGMENT_PAYLOAD = (1300, 1400)
"""Bytes of a sample per datagram under LINK_PROFILE's maxMessageSize 1400: (at least, at most)."""


def best_effort_bounds(sent: int, size_bytes: int, loss: float) -> tuple[float, float]:
    """(lowest, highest) plausible count of best-effort samples delivered whole: each of its k datagrams
    survives with probability 1 - loss, so a sample with probability (1 - loss)^k; 4 sigma of slack."""
    bounds = []
    for payload in (FRAGMENT_PAYLOAD[0], FRAGMENT_PAYLOAD[1]):
        q = (1.0 - loss) ** math.ceil(size_bytes / payload)
        bounds.append((sent * q, 4.0 * math.sqrt(sent * q * (1.0 - q)) + 1.0))
    (low, low_slack), (high, high_slack) = bounds
    return low - low_slack, high + high_slack


@pytest.mark.parametrize("loss_pct", [1, 5, 20])
def test_shore_delivery_over_a_lossy_link(link, tmp_path, loss_pct):
    link.create(multicast=False)
    if reason := link.set_loss(loss_pct):
        pytest.skip(f"no packet loss can be emulated here (the kernel offers no netem qdisc?): {reason}")
    # The radio profile of docs/network.md: UDPv4 only (LOCALHOST discovery would add shared memory,
    # which bypasses the veth and its loss), unicast peers, datagrams below the MTU.
    boat_env = dds_env("xml_profile", peer=SHORE_IP, profile_dir=tmp_path)
    shore_env = dds_env("xml_profile", peer=BOAT_IP, shore=True, profile_dir=tmp_path)
    spec = [{**t, "reliable": True} for t in LOSSY_TOPICS]
    script = tmp_path / "boat_publisher.py"
    script.write_text(PUBLISHER)
    command = [PYTHON, str(script), "--spec", json.dumps(spec), "--window", str(LOSSY_WINDOW_S)]
    command += ["--settle", str(LOSSY_SETTLE_S), "--linger", str(LOSSY_LINGER_S), "--match-timeout", str(LOSSY_MATCH_S)]
    publisher = start_in(link, "boat", command, boat_env)
    try:
        min_time = LOSSY_MATCH_S + LOSSY_SETTLE_S + LOSSY_WINDOW_S + LOSSY_LINGER_S + 2.0
        extra = ["--min-time", str(min_time)]
        extra += [arg for t in LOSSY_TOPICS if t.get("large") for arg in ("--best-effort", t["topic"])]
        topics = tuple((t["topic"], t["type"]) for t in LOSSY_TOPICS)
        _, report = subscribe_from_shore(
            link, shore_env, tmp_path, min_time, topics=topics, diag_names="", extra=tuple(extra)
        )
    finally:
        out = stop(publisher)
    lines = [line for line in out.splitlines() if line.startswith("{")]
    assert publisher.returncode == 0 and lines, out
    boat = json.loads(lines[-1])
    loss = loss_pct / 100.0
    delivered = {t: report["received"].get(t, {}).get("stamps", 0) for t in boat["sent"]}
    for t in LOSSY_TOPICS:
        sent, got = boat["sent"][t["topic"]], delivered[t["topic"]]
        if t.get("large"):
            low, high = best_effort_bounds(sent, boat["bytes"][t["topic"]], loss)
            assert low <= got <= high, (t["topic"], got, sent, (low, high), delivered)
        else:
            assert got >= math.floor(SMALL_MIN_DELIVERED[loss_pct] * sent), (t["topic"], got, sent, delivered)
