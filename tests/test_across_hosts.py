"""Across machines: a node in one network namespace ("boat"), a third-party subscriber in another
("shore"), joined only by a veth pair this test creates (10.250.0.1/24 <-> 10.250.0.2/24, no other
interface or route, so no traffic can reach any other address). Fast DDS is limited to UDPv4 so the
messages really cross the veth (no shared-memory shortcut), and the veth packet counters prove it.

Discovery set-ups from docs/network.md: SUBNET multicast, static unicast peers, a Fast DDS
discovery server, a Fast DDS XML profile; plus the negative control that LOCALHOST-only discovery
does not cross.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import shutil
import signal
import subprocess

import pytest

from seafuse_bags.launcher.dds import PROFILE_VARS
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


def subscribe_from_shore(link: VethLink, env: dict[str, str], tmp_path, timeout_s: float) -> tuple[int, dict]:
    script = tmp_path / "third_party_subscriber.py"
    script.write_text(SUBSCRIBER)
    command = [PYTHON, str(script), "--timeout", str(timeout_s), "--diag-names", "icp_aligner"]
    command += ["--topic", "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"]
    proc = subprocess.run(
        [*link.exec_prefix("shore"), *command], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120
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
