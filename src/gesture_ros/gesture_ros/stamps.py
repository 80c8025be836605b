"""ROS time conversions: ``builtin_interfaces`` Time and Duration <-> integer nanoseconds and float seconds.

Integer nanoseconds are exact; nodes keep times as nanoseconds and convert to seconds only relative to
an epoch of their own, where floats stay small. A Time before the epoch of ROS time cannot be written
(its ``sec`` would be negative): :func:`ns_to_time` clamps it to 0. Durations may be negative (ROS's
convention: ``sec`` negative, ``nanosec`` in [0, 1e9)).
"""

from __future__ import annotations

from builtin_interfaces.msg import Duration, Time

NS_PER_S = 1_000_000_000


def time_to_ns(stamp: Time) -> int:
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def time_to_seconds(stamp: Time) -> float:
    return int(stamp.sec) + int(stamp.nanosec) * 1e-9


def ns_to_time(stamp_ns: int) -> Time:
    """Integer nanoseconds -> Time (negative times clamp to 0)."""
    stamp_ns = max(0, int(stamp_ns))
    return Time(sec=stamp_ns // NS_PER_S, nanosec=stamp_ns % NS_PER_S)


def seconds_to_time(seconds: float) -> Time:
    """Float seconds -> Time, rounded to the nanosecond (negative times clamp to 0)."""
    return ns_to_time(round(seconds * NS_PER_S))


def duration_to_ns(duration: Duration) -> int:
    return int(duration.sec) * NS_PER_S + int(duration.nanosec)


def duration_to_seconds(duration: Duration) -> float:
    return int(duration.sec) + int(duration.nanosec) * 1e-9


def ns_to_duration(nanoseconds: int) -> Duration:
    seconds, nanosec = divmod(int(nanoseconds), NS_PER_S)
    return Duration(sec=seconds, nanosec=nanosec)


def seconds_to_duration(seconds: float) -> Duration:
    """Float seconds -> Duration, rounded to the nanosecond."""
    return ns_to_duration(round(seconds * NS_PER_S))
