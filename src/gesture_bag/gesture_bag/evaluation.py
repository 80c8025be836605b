"""Evaluation by bag replay: a model's synthesis from a recorded speech stream against recorded ground
truth, scored with the metrics of Levine (2009), section 6.1 (CrossCorr and Err, with and without DTW).

The replay runs **in-process and deterministically**: the bag's messages are decoded (rosbags
typestore, from the CDR bytes) and fed in bag-time order to the same ROS-free code the live nodes run —
``prosody_audio``'s pipeline for audio, :class:`gesture_model.online_grid.OnlineGrid` for x_t, and
:func:`gesture_model.inference.synthesize` (step-by-step :class:`~gesture_model.inference.OnlineDecoder`
for the online modes of section 5.5) — with the bag's receive timestamps as the clock. Nothing goes
through DDS, so the result depends only on the bag, the model and the options: the same inputs give the
same output bytes.

Bag conventions (the evaluation command's contract):

* speech: ``/speech/syllables`` (``gesture_interfaces/SyllableProsody``; start/end in ROS time, raw
  features ``mean_f0_hz``, ``mean_df0_dt_hz_per_s``, ``mean_intensity_db``, ``voiced_fraction``), or, if
  the bag has no syllables, ``/audio`` (``gesture_interfaces/AudioStamped``; header.stamp = capture time
  of the first sample), analysed with :class:`prosody_audio.prosody_pipeline.ProsodyPipeline` (its
  :class:`~prosody_audio.stream.ProsodyStream`, default ``ProsodyConfig``) exactly as the prosody node
  does in topic mode. A syllable is offered to the grid at the bag time of the message that carried it
  (syllables) or that completed it (audio).
* ground truth: ``/gesture/ground_truth``, either

  - ``gesture_interfaces/MotionHorizon`` (preferred, self-describing): step k of a message covers
    ``[first_step_stamp + k step_period, ...)`` and its value is ``mean[k]`` (``stddev`` is ignored);
    the usual form is one step per message. ``step_period`` must be the model's grid step; or
  - ``gesture_interfaces/MotionParameters`` (no stamp of its own): one message per grid step, recorded
    at the *start* of its step. The grid is the model node's: steps of 1/r from the whole second of ROS
    time at or before the first message, and a message belongs to the step whose start is nearest its
    bag time (so receive jitter up to half a step is harmless).

  A step given twice is an error. The grid's origin is the first ground-truth step, so the report's
  steps line up with the ground truth exactly; steps without ground truth are not scored, and gaps
  split the scored series into runs (DTW runs within each, as for utterances in
  :func:`gesture_model.metrics.evaluate_sequences`).

Grid: ``"online"`` (default) builds x_t with :class:`~gesture_model.online_grid.OnlineGrid` as the
model node does live (lateness allowance, late syllables clipped); ``"offline"`` with
:func:`gesture_model.time_grid.prosody_on_grid` over all syllables at once (the training corpus' rule).
Both use the model file's ``settings.silence_floor_db`` and ``steps_per_second``.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gesture_bag.bag_io import BagError, BagReader, MessageTypes
from gesture_model.features import OUTPUT_FEATURES
from gesture_model.inference import MODES, synthesize
from gesture_model.metrics import evaluate_sequences
from gesture_model.online_grid import OnlineGrid, Syllable
from gesture_model.time_grid import SyllableTable, TimeGrid, prosody_on_grid
from gesture_motion.motion_parameters import MotionParameters

FloatArray = NDArray[np.float64]
NS_PER_S = 1_000_000_000
SYLLABLES_TOPIC = "/speech/syllables"
AUDIO_TOPIC = "/audio"
GROUND_TRUTH_TOPIC = "/gesture/ground_truth"
SYLLABLE_TYPE = "gesture_interfaces/msg/SyllableProsody"
AUDIO_TYPE = "gesture_interfaces/msg/AudioStamped"
HORIZON_TYPE = "gesture_interfaces/msg/MotionHorizon"
PARAMETERS_TYPE = "gesture_interfaces/msg/MotionParameters"
GRIDS = ("online", "offline")
# a ground-truth step stamp may miss the grid by this much (integer-ns rounding of 1/3 s)
_STEP_TOLERANCE_NS = 1_000


class EvaluationError(ValueError):
    """A bag or option the evaluation cannot use; the message names the bag, topic or option."""


@dataclass(frozen=True)
class TimedSyllable:
    """A syllable in ROS time (ns) and the bag time at which it became known."""

    arrival_ns: int
    start_ns: int
    end_ns: int
    mean_f0_hz: float
    mean_df0_dt_hz_per_s: float
    mean_intensity_db: float
    voiced_fraction: float
    seq: int


@dataclass(frozen=True)
class GroundTruth:
    """Ground-truth y_t per grid step: step k starts at ``origin_ns + k * step_ns``."""

    origin_ns: int
    step_ns: int
    #: (K,) step indices, increasing, relative to ``origin_ns``
    steps: NDArray[np.int64]
    #: (K, 5) columns (T, V, D, A, C)
    values: FloatArray


@dataclass
class EvaluationResult:
    """Synthesis and scores for the ground-truth steps of one bag."""

    source: str  # "syllables" or "audio"
    mode: str
    grid: str
    steps_per_second: float
    ground_truth: GroundTruth
    synthesized: FloatArray  # (K, 5)
    x: FloatArray  # (K, 3) prosody fed to the model on the scored steps
    n_syllables: int
    n_syllables_dropped: int
    scores: dict[str, list[float]] = field(default_factory=dict)

    def as_json(self, extra: dict[str, Any] | None = None) -> str:
        """The report as JSON text: sorted keys, fixed layout, so equal results are equal bytes."""
        data: dict[str, Any] = {
            **(extra or {}),
            "source": self.source,
            "inference_mode": self.mode,
            "grid": self.grid,
            "steps_per_second": self.steps_per_second,
            "parameters": list(OUTPUT_FEATURES),
            "n_steps_scored": int(self.ground_truth.steps.size),
            "n_syllables": self.n_syllables,
            "n_syllables_dropped": self.n_syllables_dropped,
            "metrics": self.scores,
            "series": {
                "step": self.ground_truth.steps.tolist(),
                "step_start_ns": (self.ground_truth.origin_ns
                                  + self.ground_truth.steps * self.ground_truth.step_ns).tolist(),
                "ground_truth": self.ground_truth.values.tolist(),
                "synthesized": self.synthesized.tolist(),
                "x": self.x.tolist(),
            },
        }
        return json.dumps(data, sort_keys=True, indent=1, allow_nan=False) + "\n"

    def table(self) -> str:
        """The four scores per parameter, as Tables 6.1-6.3 lay them out."""
        header = f"{'':14s}" + "".join(f"{name:>9s}" for name in OUTPUT_FEATURES)
        rows = [header]
        for key, label in (("cross_corr", "CrossCorr"), ("cross_corr_dtw", "CrossCorr+DTW"),
                           ("err", "Err"), ("err_dtw", "Err+DTW")):
            rows.append(f"{label:14s}" + "".join(f"{value:9.4f}" for value in self.scores[key]))
        return "\n".join(rows)


def _ns(stamp: Any) -> int:
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def _topic_of_type(reader: BagReader, topic: str, allowed: Sequence[str]) -> str | None:
    info = reader.topics.get(topic)
    if info is None:
        return None
    if info.msgtype not in allowed:
        raise EvaluationError(f"bag {reader.path}: topic {topic} has type {info.msgtype}, expected "
                              f"{' or '.join(allowed)}")
    return info.msgtype


def read_ground_truth(reader: BagReader, types: MessageTypes, step_ns: int,
                      topic: str = GROUND_TRUTH_TOPIC) -> GroundTruth:
    """The ground-truth steps of the bag (module docstring: conventions)."""
    msgtype = _topic_of_type(reader, topic, (HORIZON_TYPE, PARAMETERS_TYPE))
    if msgtype is None:
        raise EvaluationError(f"bag {reader.path}: no ground-truth topic {topic} (MotionHorizon or "
                              f"MotionParameters); topics: {sorted(reader.topics)}")
    by_start: dict[int, tuple[FloatArray, int]] = {}  # step start ns -> (y, bag time)
    origin: int | None = None
    for message in reader.messages([topic]):
        # rosbags returns the generated dataclass typed as object
        decoded: Any = types.typestore.deserialize_cdr(message.data, msgtype)
        if msgtype == HORIZON_TYPE:
            period = _ns(decoded.step_period)
            if abs(period - step_ns) > _STEP_TOLERANCE_NS:
                raise EvaluationError(
                    f"bag {reader.path}: {topic} message at {message.timestamp_ns} ns has step_period "
                    f"{period} ns, but the model's grid step is {step_ns} ns")
            first = _ns(decoded.first_step_stamp)
            entries = [(first + round(k * period), row) for k, row in enumerate(decoded.mean)]
        else:
            if origin is None:  # the model node's epoch: a whole second of ROS time
                origin = message.timestamp_ns - message.timestamp_ns % NS_PER_S
            k = round((message.timestamp_ns - origin) / step_ns)
            entries = [(origin + k * step_ns, decoded)]
        for start_ns, row in entries:
            values = np.array([float(getattr(row, name)) for name in MotionParameters.ARRAY_ORDER])
            if not np.all(np.isfinite(values)):
                raise EvaluationError(f"bag {reader.path}: {topic} step at {start_ns} ns has non-finite values "
                                      f"{values.tolist()} (T, V, D, A, C)")
            if start_ns in by_start:
                raise EvaluationError(f"bag {reader.path}: {topic} gives the step at {start_ns} ns twice "
                                      f"(bag times {by_start[start_ns][1]} and {message.timestamp_ns} ns)")
            by_start[start_ns] = (values, message.timestamp_ns)
    if not by_start:
        raise EvaluationError(f"bag {reader.path}: {topic} holds no ground-truth steps")
    starts = sorted(by_start)
    origin_ns = starts[0]
    steps = []
    for start_ns in starts:
        k = round((start_ns - origin_ns) / step_ns)
        if abs(origin_ns + k * step_ns - start_ns) > _STEP_TOLERANCE_NS:
            raise EvaluationError(f"bag {reader.path}: {topic} step at {start_ns} ns is not on the grid of "
                                  f"{step_ns} ns steps from {origin_ns} ns")
        steps.append(k)
    return GroundTruth(origin_ns, step_ns, np.array(steps, dtype=np.int64),
                       np.array([by_start[s][0] for s in starts]))


def ground_truth_messages(values: FloatArray, origin_ns: int, step_ns: int,
                          types: MessageTypes | None = None) -> list[tuple[int, bytes]]:
    """The convention's MotionHorizon messages for y (K, 5) on consecutive steps from ``origin_ns``.

    Returns (bag timestamp = step start, CDR bytes) per step, ready for
    ``BagWriter.write(GROUND_TRUTH_TOPIC, ...)``; serialised with the rosbags typestore (no ROS needed).
    """
    types = types if types is not None else MessageTypes()
    store = types.typestore
    y = np.asarray(values, dtype=float)
    if y.ndim != 2 or y.shape[1] != len(OUTPUT_FEATURES) or not np.all(np.isfinite(y)):
        raise EvaluationError(f"ground truth must be a finite (K, 5) array of (T, V, D, A, C), got shape {y.shape}")
    time_type = store.types["builtin_interfaces/msg/Time"]
    duration_type = store.types["builtin_interfaces/msg/Duration"]
    header_type, parameters_type = store.types["std_msgs/msg/Header"], store.types[PARAMETERS_TYPE]
    horizon_type = store.types[HORIZON_TYPE]

    def stamp(ns: int) -> Any:
        return time_type(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)

    messages = []
    for k, row in enumerate(y):
        start_ns = int(origin_ns) + k * int(step_ns)
        mean = parameters_type(**{name: float(v) for name, v in zip(MotionParameters.ARRAY_ORDER, row, strict=True)})
        horizon = horizon_type(header=header_type(stamp=stamp(start_ns), frame_id="ground_truth"),
                               first_step_stamp=stamp(start_ns),
                               step_period=duration_type(sec=step_ns // NS_PER_S, nanosec=step_ns % NS_PER_S),
                               mean=[mean], stddev=[], model_name="ground_truth", inference_mode="",
                               last_syllable_seq=0, in_silence=False, parameter_reading="")
        messages.append((start_ns, bytes(store.serialize_cdr(horizon, HORIZON_TYPE))))
    return messages


def read_syllables(reader: BagReader, types: MessageTypes, topic: str = SYLLABLES_TOPIC) -> list[TimedSyllable]:
    """SyllableProsody messages in bag order, each known at its bag time."""
    syllables = []
    for message in reader.messages([topic]):
        m: Any = types.typestore.deserialize_cdr(message.data, SYLLABLE_TYPE)
        syllables.append(TimedSyllable(message.timestamp_ns, _ns(m.start), _ns(m.end), float(m.mean_f0_hz),
                                       float(m.mean_df0_dt_hz_per_s), float(m.mean_intensity_db),
                                       float(m.voiced_fraction), int(m.seq)))
    return syllables


def syllables_from_audio(reader: BagReader, types: MessageTypes, topic: str = AUDIO_TOPIC) -> list[TimedSyllable]:
    """Analyse AudioStamped messages as the prosody node does in topic mode (module docstring)."""
    from prosody_audio.audio_io import AudioFormatError
    from prosody_audio.audio_sources import TopicAudioBuffer
    from prosody_audio.prosody_pipeline import PipelineOutput, ProsodyPipeline

    buffer = TopicAudioBuffer()
    pipeline: ProsodyPipeline | None = None
    syllables: list[TimedSyllable] = []
    last_ns = 0

    def collect(output: PipelineOutput, arrival_ns: int) -> None:
        for stamped in output.syllables:
            s = stamped.syllable
            syllables.append(TimedSyllable(arrival_ns, stamped.start_ns, stamped.end_ns, float(s.mean_f0_hz),
                                           float(s.mean_df0_dt_hz_per_s), float(s.mean_intensity_db),
                                           float(s.voiced_fraction), stamped.seq))

    for message in reader.messages([topic]):
        m: Any = types.typestore.deserialize_cdr(message.data, AUDIO_TYPE)
        last_ns = message.timestamp_ns
        try:
            decoded = buffer.decode(bytes(m.audio.data), m.info.sample_format, int(m.info.channels),
                                    int(m.info.sample_rate), _ns(m.header.stamp), m.info.coding_format)
        except AudioFormatError as error:
            raise EvaluationError(f"bag {reader.path}: {topic} message at {message.timestamp_ns} ns: {error}") from None
        rate = decoded.chunk.sample_rate
        if pipeline is None:
            pipeline = ProsodyPipeline(rate)
        elif pipeline.sample_rate != rate:
            collect(pipeline.finish(), message.timestamp_ns)
            pipeline.restart(rate)
        # unstamped audio: the chunk ended when it was recorded
        stamp_ns = decoded.stamp_ns or message.timestamp_ns - round(decoded.chunk.duration_s * NS_PER_S)
        pipeline.timeline.add_anchor(pipeline.audio_time_s, stamp_ns)
        collect(pipeline.push(decoded.chunk.samples), message.timestamp_ns)
    if pipeline is not None:
        collect(pipeline.finish(), last_ns)
    return syllables


def _grid_syllable(s: TimedSyllable, origin_ns: int) -> Syllable:
    return Syllable((s.start_ns - origin_ns) / NS_PER_S, (s.end_ns - origin_ns) / NS_PER_S, s.mean_f0_hz,
                    s.mean_df0_dt_hz_per_s, s.mean_intensity_db, s.voiced_fraction, s.seq)


def online_prosody(syllables: Sequence[TimedSyllable], truth: GroundTruth, silence_floor_db: float,
                   initial_f0_hz: float, lateness_s: float) -> tuple[FloatArray, int, int]:
    """x_t for steps ``first .. last ground-truth step`` from the live grid; returns (x, first step, dropped)."""
    rate = NS_PER_S / truth.step_ns
    starts = [math.floor((s.start_ns - truth.origin_ns) / truth.step_ns) for s in syllables]
    first = min([0, *starts])  # earlier speech still informs the decoder's state
    last = int(truth.steps[-1])
    grid = OnlineGrid(silence_floor_db, initial_f0_hz, rate, lateness_s, first_step=first)
    x = []
    dropped = 0
    for s in sorted(syllables, key=lambda s: s.arrival_ns):
        now_s = (s.arrival_ns - truth.origin_ns) / NS_PER_S
        x += [step.x for step in grid.advance(now_s)]
        if not grid.add(_grid_syllable(s, truth.origin_ns), now_s).accepted:
            dropped += 1
        x += [step.x for step in grid.advance(now_s)]
    end_s = (last + 1) / rate + lateness_s  # the clock runs on until the last step is complete
    x += [step.x for step in grid.advance(end_s)]
    return np.array(x[: last - first + 1]).reshape(-1, 3), first, dropped


def offline_prosody(syllables: Sequence[TimedSyllable], truth: GroundTruth,
                    silence_floor_db: float) -> tuple[FloatArray, int]:
    """x_t for steps ``first .. last ground-truth step`` with the corpus' offline rule."""
    rate = NS_PER_S / truth.step_ns
    grid_syllables = [_grid_syllable(s, truth.origin_ns) for s in syllables]
    first = min([0, *[math.floor(s.start_s * rate) for s in grid_syllables]])
    grid = TimeGrid(rate, first, int(truth.steps[-1]) - first + 1)
    table = SyllableTable.from_syllables(grid_syllables)
    return prosody_on_grid(table, grid, silence_floor_db).x, first


def contiguous_runs(steps: NDArray[np.int64]) -> list[slice]:
    """Index ranges of consecutive step numbers."""
    breaks = np.flatnonzero(np.diff(steps) != 1) + 1
    edges = [0, *breaks.tolist(), int(steps.size)]
    return [slice(a, b) for a, b in itertools.pairwise(edges)]


def evaluate_bag(
    reader: BagReader,
    model: Any,
    settings: dict[str, Any],
    mode: str = "alpha",
    grid: str = "online",
    lateness_s: float = 0.8,
    silence_floor_db: float | None = None,
    types: MessageTypes | None = None,
    ground_truth_topic: str = GROUND_TRUTH_TOPIC,
) -> EvaluationResult:
    """Replay ``reader``'s speech through ``model`` and score it against the ground truth (module docstring)."""
    if mode not in MODES:
        raise EvaluationError(f"inference mode {mode!r}: expected one of {MODES}")
    if grid not in GRIDS:
        raise EvaluationError(f"grid {grid!r}: expected one of {GRIDS}")
    types = types if types is not None else MessageTypes()
    rate = float(settings.get("steps_per_second", 3.0))
    floor = silence_floor_db if silence_floor_db is not None else settings.get("silence_floor_db")
    if floor is None or not math.isfinite(float(floor)):
        raise EvaluationError("the model file records no settings.silence_floor_db; give --silence-floor-db")
    step_ns = round(NS_PER_S / rate)
    truth = read_ground_truth(reader, types, step_ns, ground_truth_topic)
    if _topic_of_type(reader, SYLLABLES_TOPIC, (SYLLABLE_TYPE,)) is not None:
        source, syllables = "syllables", read_syllables(reader, types)
    elif _topic_of_type(reader, AUDIO_TOPIC, (AUDIO_TYPE,)) is not None:
        source, syllables = "audio", syllables_from_audio(reader, types)
    else:
        raise BagError(f"bag {reader.path}: neither {SYLLABLES_TOPIC} (SyllableProsody) nor {AUDIO_TOPIC} "
                       f"(AudioStamped); topics: {sorted(reader.topics)}")
    if grid == "online":
        x_all, first, dropped = online_prosody(syllables, truth, float(floor), float(model.input_mean_[0]),
                                               lateness_s)
    else:
        (x_all, first), dropped = offline_prosody(syllables, truth, float(floor)), 0
    y_all = synthesize(model, x_all, mode=mode)
    scored = truth.steps - first
    synthesized = np.asarray(y_all[scored], dtype=float)
    runs = contiguous_runs(truth.steps)
    scores = evaluate_sequences([truth.values[r] for r in runs], [synthesized[r] for r in runs])
    result = EvaluationResult(source, mode, grid, rate, truth, synthesized, np.asarray(x_all[scored]),
                              len(syllables), dropped)
    result.scores = {name: [float(v) for v in getattr(scores, name)]
                     for name in ("cross_corr", "cross_corr_dtw", "err", "err_dtw")}
    return result
