"""The launcher's DDS choice (seafuse_ros.launcher.dds.choose_dds) for each environment it meets."""

from __future__ import annotations

from pathlib import Path

import pytest

from seafuse_ros.launcher.dds import LOCALHOST_PROFILE, PROFILE_VARS, UDP_PROFILE, choose_dds, profile_dir

PROFILES = Path("/opt/seafuse/ros_ws/config/dds")


def test_the_checkout_ships_both_profiles_and_they_drop_the_builtin_transports():
    found = profile_dir()
    assert found is not None
    for name in (UDP_PROFILE, LOCALHOST_PROFILE):
        text = (found / name).read_text()
        assert "<useBuiltinTransports>false</useBuiltinTransports>" in text and "<type>UDPv4</type>" in text
        assert "SHM" not in text.split("-->")[-1], name  # no shared-memory transport after the header comment
    assert "<address>127.0.0.1</address>" in (found / LOCALHOST_PROFILE).read_text()


@pytest.mark.parametrize("scope", ["", "SUBNET", "SYSTEM_DEFAULT"])
def test_auto_gives_the_udp_profile_and_keeps_the_discovery_range(scope):
    environ = {"ROS_AUTOMATIC_DISCOVERY_RANGE": scope} if scope else {}
    choice = choose_dds("auto", environ, profiles=PROFILES)
    assert choice.env == {name: str(PROFILES / UDP_PROFILE) for name in PROFILE_VARS}
    assert "UDPv4 only" in choice.note


@pytest.mark.parametrize("environ", [{"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}, {"ROS_LOCALHOST_ONLY": "1"}])
def test_auto_turns_localhost_discovery_into_the_loopback_profile(environ):
    choice = choose_dds("auto", environ, profiles=PROFILES)
    assert choice.env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(PROFILES / LOCALHOST_PROFILE)
    assert choice.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert choice.env.get("ROS_LOCALHOST_ONLY") == ("0" if "ROS_LOCALHOST_ONLY" in environ else None)


@pytest.mark.parametrize(
    "setting, environ, note",
    [
        ("none", {}, "dds_profile none"),
        (
            "auto",
            {"FASTRTPS_DEFAULT_PROFILES_FILE": "/home/me/link.xml"},
            "using your Fast DDS profile /home/me/link.xml",
        ),
        ("auto", {"FASTDDS_DEFAULT_PROFILES_FILE": "/home/me/link.xml"}, "using your Fast DDS profile"),
        ("auto", {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, "the RMW is rmw_cyclonedds_cpp"),
        ("auto", {"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"}, "discovery is OFF"),
        ("auto", {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": "10.0.0.50"}, "ROS_STATIC_PEERS"),
    ],
)
def test_auto_leaves_alone_what_it_must_not_change(setting, environ, note):
    choice = choose_dds(setting, environ, profiles=PROFILES)
    assert choice.env == {}
    assert note in choice.note


def test_an_explicit_profile_is_used_as_given_and_localhost_is_flagged():
    choice = choose_dds("/srv/boat.xml", {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}, profiles=PROFILES)
    assert choice.env == {name: "/srv/boat.xml" for name in PROFILE_VARS}
    assert "still adds its SHM transport" in choice.note


def test_without_the_profiles_folder_auto_changes_nothing_and_says_so():
    choice = choose_dds("auto", {}, profiles=None)
    assert choice.env == {} and "SHM stays on" in choice.note
