"""Conversions between the pipeline's values and ROS messages (gesture_interfaces, builtin_interfaces)."""

from __future__ import annotations

import math

from gesture_interfaces.msg import SyllableProsody
from gesture_ros.stamps import ns_to_time, time_to_ns
from prosody_audio.prosody_pipeline import StampedSyllable

__all__ = ["ns_to_time", "syllable_message", "time_to_ns"]


def _float32(value: float) -> float:
    """NaN stays NaN (the message documents it); inf would be a bug upstream, sent as NaN."""
    value = float(value)
    return value if math.isfinite(value) else math.nan


def syllable_message(stamped: StampedSyllable, frame_id: str) -> SyllableProsody:
    """One SyllableProsody: header.stamp = syllable end, header.frame_id = the voice id."""
    syllable, normalized = stamped.syllable, stamped.normalized
    message = SyllableProsody()
    message.header.stamp = ns_to_time(stamped.end_ns)
    message.header.frame_id = frame_id
    message.seq = stamped.seq % (1 << 32)
    message.start = ns_to_time(stamped.start_ns)
    message.end = ns_to_time(stamped.end_ns)
    message.peak = ns_to_time(stamped.peak_ns)
    message.mean_f0_hz = _float32(syllable.mean_f0_hz)
    message.mean_df0_dt_hz_per_s = _float32(syllable.mean_df0_dt_hz_per_s)
    message.mean_intensity_db = _float32(syllable.mean_intensity_db)
    message.voiced_fraction = min(1.0, max(0.0, float(syllable.voiced_fraction)))
    message.normalized_f0 = _float32(normalized.f0)
    message.normalized_df0_dt = _float32(normalized.df0_dt)
    message.normalized_intensity = _float32(normalized.intensity)
    message.normalization_calibrated = bool(normalized.calibrated)
    return message
