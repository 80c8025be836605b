"""Message conversions of the model node (SyllableProsody in, raw or z-scores; MotionHorizon out) and its config."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message

from gesture_interfaces.msg import MotionHorizon, SyllableProsody
from gesture_model.horizon_conversions import (
    horizon_cdr,
    horizon_message,
    message_field,
    ns_to_time,
    seconds_to_duration,
    syllable_from_message,
    time_to_ns,
)
from gesture_model.model_node import PARAMETERS
from gesture_model.online_synthesis import HorizonPrediction

NS = 1_000_000_000
EPOCH_NS = 1_797_000_000 * NS


def message() -> SyllableProsody:
    m = SyllableProsody()
    m.seq = 41
    m.start = Time(sec=1_797_000_010, nanosec=250_000_000)
    m.end = Time(sec=1_797_000_010, nanosec=500_000_000)
    m.mean_f0_hz, m.mean_df0_dt_hz_per_s, m.mean_intensity_db, m.voiced_fraction = 180.0, -40.0, 66.0, 0.75
    m.normalized_f0, m.normalized_df0_dt, m.normalized_intensity = 1.5, -0.25, math.nan
    return m


def test_raw_syllable_on_the_grid_clock() -> None:
    syllable = syllable_from_message(message(), EPOCH_NS)
    assert (syllable.start_s, syllable.end_s) == (10.25, 10.5)
    assert (syllable.mean_f0_hz, syllable.mean_df0_dt_hz_per_s, syllable.mean_intensity_db) == (180.0, -40.0, 66.0)
    assert syllable.voiced_fraction == 0.75 and syllable.seq == 41


def test_speaker_normalized_syllable_takes_the_z_scores() -> None:
    syllable = syllable_from_message(message(), EPOCH_NS, "speaker_normalized")
    assert (syllable.mean_f0_hz, syllable.mean_df0_dt_hz_per_s) == (1.5, -0.25)
    assert math.isnan(syllable.mean_intensity_db)  # passed through: the grid rejects it, naming the field
    with pytest.raises(ValueError, match="features"):
        syllable_from_message(message(), EPOCH_NS, "cepstra")


def test_horizon_message_maps_parameters_by_name_and_stamps_steps() -> None:
    means = np.array([[0.5, -1.0, -2.0, 1.5, 0.25], [0.6, -1.1, -2.1, 1.6, 0.35]])  # (T, V, D, A, C)
    prediction = HorizonPrediction(first_step=31, first_step_start_s=31 / 3, step_s=1 / 3, means=means,
                                   stddevs=means * 0 + 0.1, n_observed=1, last_syllable_seq=-1, in_silence=True)
    m = horizon_message(prediction, EPOCH_NS, EPOCH_NS + 11 * NS, "default:RemappedGaussianHMM", "gamma")
    first = m.mean[0]
    assert (first.temporal_extent_s, first.log_velocity, first.log_displacement) == (0.5, -1.0, -2.0)
    assert (first.log_acceleration, first.log_curvature) == (1.5, 0.25)
    assert m.mean[1].log_curvature == pytest.approx(0.35)
    assert len(m.stddev) == 2 and m.stddev[1].log_velocity == pytest.approx(0.1)
    assert time_to_ns(m.first_step_stamp) == EPOCH_NS + round(31 / 3 * NS)
    assert time_to_ns(m.header.stamp) == EPOCH_NS + 11 * NS
    assert (m.step_period.sec, m.step_period.nanosec) == (0, 333_333_333)
    assert m.last_syllable_seq == 0 and m.in_silence  # no syllable yet
    assert (m.model_name, m.inference_mode) == ("default:RemappedGaussianHMM", "gamma")


@pytest.mark.parametrize("steps, names, seq, in_silence, first_step", [
    (9, ("default:RemappedGaussianHMM", "alpha", "magnitude"), 41, False, 31),
    (0, ("", "", ""), -1, True, 0),  # an empty horizon still has its fields
    (2, ("m", "viterbi", "printed"), (1 << 32) + 5, False, -4),  # seq wraps; a step before the epoch clamps to 0
    (1, ("model ü", "gamma", ""), 7, True, 10_000),  # UTF-8, odd string lengths: every alignment case
])
def test_horizon_bytes_are_the_message_a_publisher_would_send(steps: int, names: tuple[str, str, str], seq: int,
                                                            in_silence: bool, first_step: int) -> None:
    rng = np.random.default_rng(steps)
    means = rng.normal(size=(steps, 5))
    prediction = HorizonPrediction(first_step=first_step, first_step_start_s=first_step / 3, step_s=1 / 3,
                                   means=means, stddevs=np.abs(means) + 0.1, n_observed=1, last_syllable_seq=seq,
                                   in_silence=in_silence)
    arguments = (prediction, EPOCH_NS, EPOCH_NS + 11 * NS + 7, *names)
    # what a subscriber takes (the message object holds float64 in its float32 fields until serialised)
    expected = deserialize_message(serialize_message(horizon_message(*arguments)), MotionHorizon)
    assert deserialize_message(horizon_cdr(*arguments), MotionHorizon) == expected


def test_time_conversions() -> None:
    assert time_to_ns(ns_to_time(EPOCH_NS + 7)) == EPOCH_NS + 7
    assert time_to_ns(ns_to_time(-5)) == 0
    duration = seconds_to_duration(2.5)
    assert (duration.sec, duration.nanosec) == (2, 500_000_000)


def test_warnings_name_the_message_field_the_value_came_from() -> None:
    assert message_field("mean_f0_hz", "raw") == "mean_f0_hz"
    assert message_field("mean_f0_hz", "speaker_normalized") == "normalized_f0"
    assert message_field("mean_intensity_db", "speaker_normalized") == "normalized_intensity"
    assert message_field("end_s", "raw") == "end"
    assert message_field("voiced_fraction", "speaker_normalized") == "voiced_fraction"


def test_config_file_lists_every_parameter_with_its_default(repo_root: Path) -> None:
    config = yaml.safe_load((repo_root / "config" / "gesture_model.yaml").read_text())
    values = config["gesture_model"]["ros__parameters"]
    assert set(values) == set(PARAMETERS.defaults())
    for name, default in PARAMETERS.defaults().items():
        if isinstance(default, float) and math.isnan(default):
            assert math.isnan(values[name]), name
        else:
            assert values[name] == default and type(values[name]) is type(default), name
