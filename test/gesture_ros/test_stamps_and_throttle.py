"""ROS time conversions and the warning throttle."""

from __future__ import annotations

from builtin_interfaces.msg import Duration, Time

from gesture_ros.stamps import (
    NS_PER_S,
    duration_to_ns,
    duration_to_seconds,
    ns_to_duration,
    ns_to_time,
    seconds_to_duration,
    seconds_to_time,
    time_to_ns,
    time_to_seconds,
)
from gesture_ros.throttle import ThrottledWarnings


def test_time_round_trips_in_nanoseconds_and_clamps_before_the_epoch() -> None:
    stamp_ns = 1_700_000_000 * NS_PER_S + 123_456_789
    assert time_to_ns(ns_to_time(stamp_ns)) == stamp_ns
    assert (ns_to_time(-5).sec, ns_to_time(-5).nanosec) == (0, 0)
    assert time_to_seconds(Time(sec=3, nanosec=250_000_000)) == 3.25
    stamp = seconds_to_time(2.0000000004)  # rounded to the nanosecond
    assert (stamp.sec, stamp.nanosec) == (2, 0)


def test_durations_keep_ros_sign_convention() -> None:
    half = seconds_to_duration(-0.5)
    assert (half.sec, half.nanosec) == (-1, 500_000_000)
    assert duration_to_ns(half) == -NS_PER_S // 2 and duration_to_seconds(half) == -0.5
    third = seconds_to_duration(1 / 3)
    assert (third.sec, third.nanosec) == (0, 333_333_333)
    assert duration_to_ns(ns_to_duration(7 * NS_PER_S + 1)) == 7 * NS_PER_S + 1
    assert duration_to_seconds(Duration(sec=2, nanosec=500_000_000)) == 2.5


def test_warnings_are_throttled_per_key_and_count_what_was_held_back() -> None:
    shown: list[str] = []
    warnings = ThrottledWarnings(5.0, shown.append)
    assert warnings.warn("mean", "bad mean", 0.0)
    assert not warnings.warn("mean", "bad mean", 1.0)
    assert not warnings.warn("mean", "bad mean", 4.9)
    assert warnings.warn("stddev", "bad stddev", 1.0)  # another key is not held back
    assert warnings.warn("mean", "bad mean", 5.0)
    assert shown == ["bad mean", "bad stddev", "bad mean (2 more like it since the last warning)"]
    always = ThrottledWarnings(0.0, shown.append)
    assert always.warn("k", "a") and always.warn("k", "b")  # interval 0: every one, on the monotonic clock
