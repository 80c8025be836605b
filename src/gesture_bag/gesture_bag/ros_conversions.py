"""rclpy helpers shared by the recorder and player nodes: QoS profiles <-> bag records, message
classes by type name.

rclpy's QoS enums carry rmw's numeric values, which are also the values rosbags (and rosbag2)
use, so policies convert by value; durations convert through nanoseconds (rmw's "infinite",
2^63 - 1 ns, becomes rosbag2's ``{sec: 9223372036, nsec: 854775807}`` and back).
"""

from __future__ import annotations

import importlib
from typing import Any

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from gesture_bag.bag_io import AdaptedQos, BagError
from gesture_ros.stamps import NS_PER_S


def _time(duration: Duration) -> QosTime:
    seconds, nanoseconds = divmod(int(duration.nanoseconds), NS_PER_S)
    return QosTime(seconds, nanoseconds)


def qos_record(profile: QoSProfile) -> Qos:
    """An offered QoS profile (as the graph API reports a publisher's) in rosbag2's form."""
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


def rclpy_qos(qos: AdaptedQos) -> QoSProfile:
    """The rclpy profile for a replayed or recorded topic (KEEP_LAST of ``qos.depth``)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=qos.depth,
        reliability=ReliabilityPolicy.RELIABLE if qos.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if qos.transient_local else DurabilityPolicy.VOLATILE,
    )


def message_class(msgtype: str) -> Any:
    """The generated Python class of ``pkg/msg/Name`` (BagError naming the type if it does not import)."""
    parts = msgtype.split("/")
    if len(parts) != 3:
        raise BagError(f"message type {msgtype!r}: expected 'package/msg/Name'")
    package, kind, name = parts
    try:
        module = importlib.import_module(f"{package}.{kind}")
        return getattr(module, name)
    except (ImportError, AttributeError) as error:
        raise BagError(f"message type {msgtype!r}: no Python class ({error}); is its package installed "
                       f"and sourced?") from error
