"""QoS as stored in rosbag2 metadata (rosbags `Qos`) <-> rclpy `QoSProfile`.

The recorder stores the QoS its publishers offered; the player publishes with it, so sensor
topics stay best-effort and latched topics stay transient-local, as rosbag2 does.
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.duration import Duration
from rclpy.qos import (
    QoSDurabilityPolicy,
    QoSHistoryPolicy,
    QoSLivelinessPolicy,
    QoSProfile,
    QoSReliabilityPolicy,
)
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

# rclpy reports "infinite" durations as this many seconds; rosbag2 stores them the same way.
_INFINITE_S = 9223372036


def _time(duration: Duration) -> QosTime:
    ns = duration.nanoseconds
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def _duration(t: QosTime) -> Duration:
    if t.sec >= _INFINITE_S or (t.sec == 0 and t.nsec == 0):
        return Duration()  # 0 = the rmw default (infinite)
    return Duration(seconds=t.sec, nanoseconds=t.nsec)


def to_bag_qos(profile: QoSProfile) -> Qos:
    """rosbags Qos record of an rclpy QoSProfile (e.g. an endpoint's offered QoS)."""
    return Qos(
        history=QosHistory(int(profile.history)),
        depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=_time(profile.deadline),
        lifespan=_time(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def playback_qos(recorded: Sequence[Qos], *, default_depth: int = 10) -> QoSProfile:
    """Publisher QoS for replaying a topic recorded with these offered profiles.

    Mixed offers are reduced the way `ros2 bag play` does: reliable and transient-local only if
    every recorded publisher offered it, so that every original subscriber still matches.
    """
    if not recorded:
        return QoSProfile(depth=default_depth)
    reliable = all(q.reliability == QosReliability.RELIABLE for q in recorded)
    latched = all(q.durability == QosDurability.TRANSIENT_LOCAL for q in recorded)
    depth = max(max(int(q.depth) for q in recorded), 1)
    first = recorded[0]
    return QoSProfile(
        history=QoSHistoryPolicy.KEEP_LAST,
        depth=max(depth, default_depth),  # graph-discovered QoS has depth 0 (unknown)
        reliability=QoSReliabilityPolicy.RELIABLE if reliable else QoSReliabilityPolicy.BEST_EFFORT,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL if latched else QoSDurabilityPolicy.VOLATILE,
        deadline=_duration(first.deadline),
        lifespan=_duration(first.lifespan),
        liveliness=QoSLivelinessPolicy.AUTOMATIC,
    )


def subscription_qos(offered: Sequence[QoSProfile], *, depth: int = 100) -> QoSProfile:
    """Recorder subscription QoS compatible with every offered publisher profile."""
    reliable = bool(offered) and all(p.reliability == QoSReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(p.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=QoSHistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=QoSReliabilityPolicy.RELIABLE if reliable else QoSReliabilityPolicy.BEST_EFFORT,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL if latched else QoSDurabilityPolicy.VOLATILE,
    )
