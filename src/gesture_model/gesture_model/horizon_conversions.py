"""Conversions between the model node's values and ROS messages (gesture_interfaces, builtin_interfaces).

* ``SyllableProsody`` -> :class:`gesture_model.online_grid.Syllable` (raw or speaker-normalised features,
  whichever the model was trained on), times in seconds on the grid clock:
  ROS time minus the node's *epoch* (a whole second of ROS time, in integer nanoseconds, so step
  boundaries stay exact multiples of the step length and float seconds stay small).
* :class:`gesture_model.online_synthesis.HorizonPrediction` -> ``MotionHorizon`` (sections 5.5 and 7.1):
  ``first_step_stamp`` = epoch + first_step / r, ``step_period`` = 1 / r, one ``MotionParameters`` per
  step for the mean and one for the standard deviation, mapped by name from y = (T, V, D, A, C)
  (:attr:`gesture_motion.motion_parameters.MotionParameters.ARRAY_ORDER`); :func:`horizon_cdr` is the same
  message as the bytes a publisher sends (what the node publishes: no message object per step).
"""

from __future__ import annotations

import numpy as np

from gesture_interfaces.msg import MotionHorizon, SyllableProsody
from gesture_interfaces.msg import MotionParameters as MotionParametersMsg
from gesture_model.online_grid import Syllable
from gesture_model.online_synthesis import HorizonPrediction
from gesture_motion.motion_parameters import MotionParameters
from gesture_ros.cdr import CdrWriter
from gesture_ros.stamps import NS_PER_S, ns_to_time, seconds_to_duration, time_to_ns

__all__ = ["NS_PER_S", "PARAMETER_COLUMNS", "horizon_cdr", "horizon_message", "message_field", "ns_to_time",
           "parameters_message", "seconds_to_duration",
           "syllable_from_message", "time_to_ns"]

_UINT32 = 1 << 32

#: for each MotionParameters message field, in the message's order, its column in (T, V, D, A, C)
PARAMETER_COLUMNS: tuple[int, ...] = tuple(
    MotionParameters.ARRAY_ORDER.index(name) for name in MotionParametersMsg.get_fields_and_field_types())


#: SyllableProsody field behind each Syllable feature, per kind of features
_MESSAGE_FIELDS = {
    "raw": {"mean_f0_hz": "mean_f0_hz", "mean_df0_dt_hz_per_s": "mean_df0_dt_hz_per_s",
            "mean_intensity_db": "mean_intensity_db"},
    "speaker_normalized": {"mean_f0_hz": "normalized_f0", "mean_df0_dt_hz_per_s": "normalized_df0_dt",
                           "mean_intensity_db": "normalized_intensity"},
}


def message_field(syllable_field: str, features: str) -> str:
    """The SyllableProsody field a :class:`Syllable` field was read from (times: ``start``/``end``)."""
    if syllable_field in ("start_s", "end_s"):
        return syllable_field.removesuffix("_s")
    return _MESSAGE_FIELDS[features].get(syllable_field, syllable_field)


def syllable_from_message(message: SyllableProsody, epoch_ns: int, features: str = "raw") -> Syllable:
    """A syllable on the grid clock (seconds since ``epoch_ns``); values are checked later by the grid.

    ``features``: "raw" takes the ``mean_*`` fields (Hz, Hz/s, dB), "speaker_normalized" the
    ``normalized_*`` z-scores (the :class:`Syllable` field names stay those of the raw features).
    """
    if features not in _MESSAGE_FIELDS:
        raise ValueError(f"features must be one of {tuple(_MESSAGE_FIELDS)}, got {features!r}")
    fields = _MESSAGE_FIELDS[features]
    f0, slope, intensity = (float(getattr(message, fields[name])) for name in (
        "mean_f0_hz", "mean_df0_dt_hz_per_s", "mean_intensity_db"))
    return Syllable(
        start_s=(time_to_ns(message.start) - epoch_ns) / NS_PER_S,
        end_s=(time_to_ns(message.end) - epoch_ns) / NS_PER_S,
        mean_f0_hz=f0,
        mean_df0_dt_hz_per_s=slope,
        mean_intensity_db=intensity,
        voiced_fraction=float(message.voiced_fraction),
        seq=int(message.seq),
    )


def parameters_message(values: object) -> MotionParametersMsg:
    """One (5,) row in the order (T, V, D, A, C) -> MotionParameters, field by field."""
    row = [float(v) for v in values]  # type: ignore[attr-defined]
    return MotionParametersMsg(**dict(zip(MotionParameters.ARRAY_ORDER, row, strict=True)))


def horizon_message(
    prediction: HorizonPrediction, epoch_ns: int, stamp_ns: int, model_name: str, inference_mode: str,
    parameter_reading: str = "",
) -> MotionHorizon:
    message = MotionHorizon()
    message.header.stamp = ns_to_time(stamp_ns)
    message.first_step_stamp = ns_to_time(
        epoch_ns + round(prediction.first_step * prediction.step_s * NS_PER_S))
    message.step_period = seconds_to_duration(prediction.step_s)
    message.mean = [parameters_message(row) for row in prediction.means]
    message.stddev = [parameters_message(row) for row in prediction.stddevs]
    message.model_name = model_name
    message.inference_mode = inference_mode
    message.parameter_reading = parameter_reading
    message.last_syllable_seq = max(prediction.last_syllable_seq, 0) % _UINT32
    message.in_silence = bool(prediction.in_silence)
    return message


def horizon_cdr(
    prediction: HorizonPrediction, epoch_ns: int, stamp_ns: int, model_name: str, inference_mode: str,
    parameter_reading: str = "",
) -> bytes:
    """:func:`horizon_message` serialised as a publisher sends it (CDR): ``deserialize_message`` of it equals
    the message (test_model_node_conversions.py)."""
    writer = CdrWriter()
    # the stamps as ns_to_time and seconds_to_duration make them, without their message objects
    writer.time(*divmod(max(0, int(stamp_ns)), NS_PER_S))
    writer.string("")  # header.frame_id
    writer.time(*divmod(max(0, epoch_ns + round(prediction.first_step * prediction.step_s * NS_PER_S)), NS_PER_S))
    writer.time(*divmod(round(prediction.step_s * NS_PER_S), NS_PER_S))
    columns = list(PARAMETER_COLUMNS)
    writer.float32_rows(np.asarray(prediction.means, dtype=float).reshape(-1, len(columns))[:, columns])
    writer.float32_rows(np.asarray(prediction.stddevs, dtype=float).reshape(-1, len(columns))[:, columns])
    for text in (model_name, inference_mode, parameter_reading):
        writer.string(text)
    writer.u32(max(prediction.last_syllable_seq, 0) % _UINT32)
    writer.boolean(bool(prediction.in_silence))
    return writer.bytes()
