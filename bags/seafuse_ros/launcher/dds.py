"""The DDS transport settings `seafuse launch` gives its nodes (suite key `dds_profile`).

Why the launcher touches DDS at all: with Fast DDS 2.14 (ROS 2 Jazzy) a subscriber process killed
with SIGKILL can leave a publisher's shared-memory (SHM) transport unable to deliver large samples
(230 kB camera images) to every subscriber on the host, respawned ones included, while small
topics and the >512 kB clouds (which never fit an SHM segment and go over UDP) keep flowing. The
suite's fault test hit it in most runs; with the nodes on UDP only it passes (docs/network.md,
"Shared memory and respawned nodes"). Respawning killed nodes is the launcher's job, so by default
it keeps its nodes off SHM:

* no Fast DDS profile set by the user: `ros_ws/config/dds/fastdds_udp.xml` (UDPv4 only);
* `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`: rmw_fastrtps then adds SHM whatever the profile says,
  so the nodes get `fastdds_localhost.xml` (UDPv4 on loopback) with the range SYSTEM_DEFAULT,
  which keeps discovery on the host and still talks to LOCALHOST-mode participants;
* left alone: a profile the user set, `ROS_STATIC_PEERS` with LOCALHOST (the static peers are
  rmw's LOCALHOST feature), discovery OFF, another RMW, or `dds_profile: none`.

Both profiles also ask for 4 MiB socket buffers: over UDP with Linux's 208 KiB default, a 2 MB
cloud at 20 Hz arrived 53 times in 200 (default transports: clouds above the 512 kB SHM segment
always take UDP) and a 230 kB image 140 in 200; with the profile 200 of 200. `seafuse bag record`
and `play` make the same choice for themselves (`apply_to_this_process`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

# Fast DDS 2.x reads the first name, 3.x the second; both are set so either finds the profile.
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
UDP_PROFILE = "fastdds_udp.xml"
LOCALHOST_PROFILE = "fastdds_localhost.xml"


@dataclass(frozen=True)
class DdsChoice:
    """What the nodes' environment gets, and one line saying why for the launcher log."""

    env: dict[str, str] = field(default_factory=dict)
    note: str = ""


def profile_dir() -> Path | None:
    """ros_ws/config/dds of this checkout ($SEAFUSE_ROOT, else found from this file), or None."""
    roots = [os.environ.get("SEAFUSE_ROOT", "")] + [str(p) for p in Path(__file__).resolve().parents]
    for root in filter(None, roots):
        candidate = Path(root) / "ros_ws" / "config" / "dds"
        if (candidate / UDP_PROFILE).is_file():
            return candidate
    return None


def _profile_env(path: Path) -> dict[str, str]:
    return {name: str(path) for name in PROFILE_VARS}


def choose_dds(setting: str, environ: Mapping[str, str], *, profiles: Path | None) -> DdsChoice:
    """The DDS environment for the nodes given the suite's `dds_profile` and the launcher's env.

    `setting` is "auto", "none" or the path of a Fast DDS XML profile (already resolved).
    """
    if setting == "none":
        return DdsChoice(note="dds_profile none: the middleware's own transports (SHM included)")
    rmw = environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if not rmw.startswith("rmw_fastrtps"):
        return DdsChoice(note=f"dds_profile {setting}: not applied, the RMW is {rmw}")
    user_profile = next((environ[name] for name in PROFILE_VARS if environ.get(name)), "")
    if setting == "auto" and user_profile:
        return DdsChoice(note=f"dds_profile auto: using your Fast DDS profile {user_profile}")
    localhost_only = environ.get("ROS_LOCALHOST_ONLY", "0") == "1"
    scope = environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "") or ("LOCALHOST" if localhost_only else "SUBNET")
    if setting != "auto":
        note = f"dds_profile {setting}"
        if scope == "LOCALHOST":
            note += " (with LOCALHOST discovery rmw_fastrtps still adds its SHM transport)"
        return DdsChoice(env=_profile_env(Path(setting)), note=note)
    if scope == "OFF":
        return DdsChoice(note="dds_profile auto: discovery is OFF, transports left alone")
    if profiles is None:
        return DdsChoice(note="dds_profile auto: ros_ws/config/dds not found, SHM stays on (see docs/network.md)")
    if scope == "LOCALHOST":
        if environ.get("ROS_STATIC_PEERS"):
            return DdsChoice(note="dds_profile auto: LOCALHOST with ROS_STATIC_PEERS kept, so SHM stays on")
        env = _profile_env(profiles / LOCALHOST_PROFILE)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
        if localhost_only:
            env["ROS_LOCALHOST_ONLY"] = "0"  # only when set: rcl warns about the variable whenever it exists
        return DdsChoice(
            env=env, note=f"dds_profile auto: LOCALHOST discovery as UDP on loopback, no SHM ({LOCALHOST_PROFILE})"
        )
    return DdsChoice(
        env=_profile_env(profiles / UDP_PROFILE), note=f"dds_profile auto: UDPv4 only, no SHM ({UDP_PROFILE})"
    )


def apply_to_this_process(environ: dict[str, str] | None = None) -> str:
    """The "auto" choice for a SeaFuse CLI participant (bag record/play), written into this
    process's environment; call before rclpy.init(). Returns the note."""
    environ = os.environ if environ is None else environ
    choice = choose_dds("auto", environ, profiles=profile_dir())
    environ.update(choice.env)
    return choice.note
