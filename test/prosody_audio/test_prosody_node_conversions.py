"""Pipeline values -> SyllableProsody fields (no DDS needed)."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time

from prosody_audio.normalization import NormalizedProsody
from prosody_audio.prosody_pipeline import StampedSyllable
from prosody_audio.ros_conversions import ns_to_time, syllable_message, time_to_ns
from prosody_audio.stream import Syllable


def test_time_round_trip_and_clamp() -> None:
    assert time_to_ns(ns_to_time(1_234_567_890_123)) == 1_234_567_890_123
    assert ns_to_time(1_500_000_000) == Time(sec=1, nanosec=500_000_000)
    assert ns_to_time(-5) == Time(sec=0, nanosec=0)


def test_syllable_message_fields() -> None:
    syllable = Syllable(
        start_s=0.1, end_s=0.3, peak_s=0.2, mean_f0_hz=math.nan, mean_df0_dt_hz_per_s=math.inf,
        mean_intensity_db=62.5, voiced_fraction=1.0000001, decided_at_s=0.4,
    )
    stamped = StampedSyllable(
        seq=(1 << 32) + 7, syllable=syllable, normalized=NormalizedProsody(math.nan, 0.5, -1.25, True),
        start_ns=10_100_000_000, end_ns=10_300_000_000, peak_ns=10_200_000_000,
    )
    message = syllable_message(stamped, "voice_3")
    assert message.header.frame_id == "voice_3" and message.header.stamp == message.end
    assert message.seq == 7  # uint32 wraps instead of raising
    assert (time_to_ns(message.start), time_to_ns(message.peak), time_to_ns(message.end)) == (
        10_100_000_000, 10_200_000_000, 10_300_000_000,
    )
    assert math.isnan(message.mean_f0_hz) and math.isnan(message.mean_df0_dt_hz_per_s)  # inf is not a value
    assert message.mean_intensity_db == 62.5 and message.voiced_fraction == 1.0
    assert math.isnan(message.normalized_f0) and message.normalized_intensity == -1.25
    assert message.normalization_calibrated
