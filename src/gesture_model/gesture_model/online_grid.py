"""The online time grid: x_t from syllables as they arrive (Levine 2009, sections 5.1, 6.2 and 7.1).

Section 7.1: live speech "is segmented into syllables progressively [...] and each new syllable is fed
to the body language model as soon as it is observed". The models consume x_t = (F0, dF0/dt, I) on the
grid of 3 steps per second (section 6.2). :class:`OnlineGrid` is the streaming counterpart of
:func:`gesture_model.time_grid.prosody_on_grid`: it takes syllables one at a time and emits x_t for each
step once the step is *complete*, with exactly the offline rules (overlap weighting, silence filled at
the silence floor, F0 carried, dF0/dt 0 where unmeasured; see :mod:`gesture_model.time_grid`).

Clock. Times are seconds on one clock for syllables and "now" (the node uses ROS time minus an epoch
that is a whole number of steps). Step k covers ``[k / r, (k + 1) / r)``, as offline with
``audio_offset_s = 0``; the grid starts at step ``first_step``.

When a step is complete. Syllables arrive in time order (the progressive segmenter publishes each one
when its closing boundary is known; out-of-order ones are rejected, below), so no syllable can add to
step k once either

* an accepted syllable reaches its end: ``latest_end >= (k + 1) / r`` (every later syllable starts at or
  after that end), or
* the clock has passed its end by the lateness allowance: ``now >= (k + 1) / r + lateness_s``.

The second rule bounds the delay in silence. A syllable counts in full when its message arrives within
``lateness_s`` of its *start* (the step holding its start closes no earlier than that), so ``lateness_s``
should cover a syllable's length plus the segmenter's publishing delay.

What is dropped (:class:`Verdict` says why, naming the field and value):

* invalid: times not finite, ``end < start``, duration above :data:`MAX_SYLLABLE_S`; voiced fraction
  outside [0, 1]; a syllable ending more than ``max_future_s`` after now (a clock mismatch between
  publisher and node); features outside :class:`FeatureRanges` — raw: intensity not finite or outside
  [0, 130] dB, F0 infinite or outside [30, 1000] Hz, |dF0/dt| infinite or above 10 000 Hz/s; speaker
  z-scores: beyond +-25. NaN F0 and dF0/dt are *valid*: the SyllableProsody message defines them as
  "no voiced frame" (unvoiced syllables still count for I).
* out of order: it starts before the end of the previous accepted syllable (duplicates included).
* late: it ends at or before the start of the first step not yet emitted (nothing left to add to).
  A syllable that straddles that boundary is accepted and only its part inside open steps counts
  (``Verdict.clipped_s`` says how much was lost).

Online vs offline differ in one place: offline, steps before the first voiced step take that step's
F0 (a look-ahead); online they take ``initial_f0_hz`` (the node passes the model's training mean F0).
From the first voiced step on the two agree exactly.

Units. The grid is unit-agnostic except for the plausibility ranges: it emits x in the units of the
syllables it is given, either *raw* (Hz, Hz/s, dB; the message's ``mean_*`` fields) or per-speaker
*z-scores* (the ``normalized_*`` fields), the two feature sets a corpus of :mod:`gesture_model.corpus`
holds. Which one a model was trained on is ``settings.prosody_features`` ("raw" or "speaker_normalized")
in its file, written by ``gesture-train`` with ``settings.silence_floor`` (the silence fill in the
same units); the models then standardise x themselves with the training mean and scale stored in the
file's ``feature_normalisation`` (:mod:`gesture_model.model_io`).

Partial steps (:meth:`OnlineGrid.partial_steps`): the open steps up to the newest syllable's end, with x
over the *observed* part of the last one (speech so far, silence floor only for observed gaps), so a
prediction can be refreshed as soon as a syllable arrives.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from gesture_model.time_grid import DEFAULT_STEPS_PER_SECOND

FloatArray = NDArray[np.float64]

MAX_SYLLABLE_S = 5.0


@dataclass(frozen=True)
class FeatureRanges:
    """Plausible values of one kind of prosody features; outside them a value is a bug or a corrupt message."""

    name: str
    units: tuple[str, str, str]
    f0: tuple[float, float]
    max_abs_df0_dt: float
    intensity: tuple[float, float]


#: x in Hz, Hz/s, dB (the SyllableProsody mean_* fields)
RAW_RANGES = FeatureRanges("raw", ("Hz", "Hz/s", "dB"), (30.0, 1000.0), 10_000.0, (0.0, 130.0))
#: per-speaker z-scores (the normalized_* fields): |z| beyond 25 spreads is no voice
SPEAKER_NORMALIZED_RANGES = FeatureRanges("speaker_normalized", ("z", "z", "z"), (-25.0, 25.0), 25.0,
                                          (-25.0, 25.0))
FEATURE_RANGES = {ranges.name: ranges for ranges in (RAW_RANGES, SPEAKER_NORMALIZED_RANGES)}
# same tolerance as time_grid for "this step has a voiced / sloped syllable"
_EPS = 1e-9
# time comparisons: syllable boundaries are stamped in integer nanoseconds
_TIME_SLACK_S = 1e-6

Status = Literal["accepted", "clipped", "late", "out_of_order", "invalid"]


@dataclass(frozen=True)
class Syllable:
    """One syllable's boundaries (seconds, grid clock) and mean prosody (raw units; NaN F0 = unvoiced)."""

    start_s: float
    end_s: float
    mean_f0_hz: float
    mean_df0_dt_hz_per_s: float
    mean_intensity_db: float
    voiced_fraction: float
    seq: int = -1


@dataclass(frozen=True)
class Verdict:
    """What :meth:`OnlineGrid.add` did with a syllable."""

    status: Status
    message: str = ""
    #: the offending field and value, for rejections
    field: str = ""
    value: float = math.nan
    #: seconds of the syllable that fell into steps already emitted (status "clipped")
    clipped_s: float = 0.0

    @property
    def accepted(self) -> bool:
        return self.status in ("accepted", "clipped")


@dataclass(frozen=True)
class GridStep:
    """x_t of one step (section 5.1) and how much of it was speech."""

    index: int
    start_s: float
    #: (3,) F0 (Hz), dF0/dt (Hz/s), I (dB)
    x: FloatArray
    speech_fraction: float
    voiced_fraction: float
    #: seconds of the step observed so far (the step length for complete steps)
    observed_s: float


def check_syllable(syllable: Syllable, ranges: FeatureRanges = RAW_RANGES) -> Verdict | None:
    """The first invalid field of a syllable as an "invalid" verdict, or None if it is plausible."""
    def bad(field: str, value: float, why: str) -> Verdict:
        return Verdict("invalid", f"{field}={value!r}: {why}", field, float(value))

    for field in ("start_s", "end_s"):
        value = float(getattr(syllable, field))
        if not math.isfinite(value):
            return bad(field, value, "not a finite time")
    duration = syllable.end_s - syllable.start_s
    if duration < 0:
        return bad("end_s", syllable.end_s, f"before start_s={syllable.start_s!r} (negative duration)")
    if duration > MAX_SYLLABLE_S:
        return bad("end_s", syllable.end_s, f"duration {duration:.3f} s exceeds {MAX_SYLLABLE_S:g} s")
    f0_units, slope_units, intensity_units = ranges.units
    intensity = float(syllable.mean_intensity_db)
    low, high = ranges.intensity
    if not (math.isfinite(intensity) and low <= intensity <= high):
        return bad("mean_intensity_db", intensity, f"expected a finite value in [{low:g}, {high:g}] {intensity_units}")
    f0 = float(syllable.mean_f0_hz)
    low, high = ranges.f0
    if not math.isnan(f0) and not low <= f0 <= high:
        return bad("mean_f0_hz", f0, f"expected NaN (unvoiced) or a value in [{low:g}, {high:g}] {f0_units}")
    slope = float(syllable.mean_df0_dt_hz_per_s)
    if not math.isnan(slope) and not abs(slope) <= ranges.max_abs_df0_dt:
        return bad("mean_df0_dt_hz_per_s", slope,
                   f"expected NaN or |value| <= {ranges.max_abs_df0_dt:g} {slope_units}")
    voiced = float(syllable.voiced_fraction)
    if not 0.0 <= voiced <= 1.0:
        return bad("voiced_fraction", voiced, "expected a value in [0, 1]")
    return None


class OnlineGrid:
    """Streaming x_t on the grid of :mod:`gesture_model.time_grid`; see the module docstring.

    Typical use: ``add(syllable, now)`` for every message, ``advance(now)`` on every clock tick and after
    every accepted syllable; each returned :class:`GridStep` is fed to the decoder once, in order.
    """

    def __init__(
        self,
        silence_floor: float,
        initial_f0_hz: float,
        steps_per_second: float = DEFAULT_STEPS_PER_SECOND,
        lateness_s: float = 0.8,
        first_step: int = 0,
        max_future_s: float = MAX_SYLLABLE_S,
        ranges: FeatureRanges = RAW_RANGES,
    ) -> None:
        for name, value in (("silence_floor", silence_floor), ("initial_f0_hz", initial_f0_hz)):
            if not math.isfinite(value):
                raise ValueError(f"OnlineGrid: {name} must be finite, got {value!r}")
        if not (math.isfinite(steps_per_second) and steps_per_second > 0):
            raise ValueError(f"OnlineGrid: steps_per_second must be a positive number, got {steps_per_second!r}")
        if not (math.isfinite(lateness_s) and lateness_s >= 0):
            raise ValueError(f"OnlineGrid: lateness_s must be >= 0 seconds, got {lateness_s!r}")
        if not (math.isfinite(max_future_s) and max_future_s >= 0):
            raise ValueError(f"OnlineGrid: max_future_s must be >= 0 seconds, got {max_future_s!r}")
        self.silence_floor = float(silence_floor)
        self.initial_f0_hz = float(initial_f0_hz)
        self.steps_per_second = float(steps_per_second)
        self.lateness_s = float(lateness_s)
        self.max_future_s = float(max_future_s)
        self.ranges = ranges
        self.next_step = int(first_step)
        self._pending: list[Syllable] = []
        self._carried_f0 = self.initial_f0_hz
        self.latest_end_s = -math.inf
        self.last_seq = -1

    @property
    def step_s(self) -> float:
        return 1.0 / self.steps_per_second

    def step_start_s(self, index: int) -> float:
        """Start of step ``index``: ``index / r`` exactly as offline (``TimeGrid.starts_s``)."""
        return index / self.steps_per_second

    @property
    def carried_f0_hz(self) -> float:
        """F0 a step without voiced speech takes now: the last emitted step's (``initial_f0_hz`` at first)."""
        return self._carried_f0

    @property
    def open_from_s(self) -> float:
        """Start of the first step not yet emitted; syllable time before it no longer counts."""
        return self.step_start_s(self.next_step)

    # ------------------------------------------------------------------------------------------ input
    def add(self, syllable: Syllable, now_s: float = math.inf) -> Verdict:
        """Validate and keep a syllable; the verdict says whether and why it was dropped."""
        invalid = check_syllable(syllable, self.ranges)
        if invalid is not None:
            return invalid
        if syllable.end_s > now_s + self.max_future_s:
            return Verdict("invalid", f"end_s={syllable.end_s!r} is {syllable.end_s - now_s:.3f} s after now "
                           f"({now_s!r}): publisher and node clocks disagree", "end_s", syllable.end_s)
        if syllable.start_s < self.latest_end_s - _TIME_SLACK_S:
            return Verdict("out_of_order", f"start_s={syllable.start_s!r} is before the end of the previous "
                           f"syllable ({self.latest_end_s!r})", "start_s", syllable.start_s)
        open_from = self.open_from_s
        if syllable.end_s <= open_from:
            return Verdict("late", f"end_s={syllable.end_s!r} is at or before {open_from!r}, the start of the "
                           f"first step not yet emitted (lateness allowance {self.lateness_s:g} s)",
                           "end_s", syllable.end_s)
        self.latest_end_s = max(self.latest_end_s, syllable.end_s)
        self.last_seq = syllable.seq
        self._pending.append(syllable)
        lost = open_from - syllable.start_s
        if lost > _TIME_SLACK_S:
            return Verdict("clipped", f"{lost:.3f} s of it fell into steps already emitted", "start_s",
                           syllable.start_s, lost)
        return Verdict("accepted")

    # ------------------------------------------------------------------------------------------ output
    def due_steps(self, now_s: float) -> int:
        """How many steps :meth:`advance` would emit now: those complete by speech or by the clock."""
        end_by_clock = math.floor((now_s - self.lateness_s) * self.steps_per_second + _EPS)
        # exact comparisons for speech: a syllable touching the next step must not close it
        end_by_speech = self.next_step
        while self.step_start_s(end_by_speech + 1) <= self.latest_end_s:
            end_by_speech += 1
        return max(0, max(end_by_clock, end_by_speech) - self.next_step)

    def advance(self, now_s: float) -> list[GridStep]:
        """Emit every complete step, oldest first (each exactly once)."""
        steps = []
        for _ in range(self.due_steps(now_s)):
            step = self._make_step(self.next_step, self.step_s)
            self._carried_f0 = float(step.x[0])
            self.next_step += 1
            steps.append(step)
        self._forget_before(self.open_from_s)
        return steps

    def partial_steps(self) -> list[GridStep]:
        """Open steps up to the newest syllable's end, the last one over its observed part only."""
        if not self.latest_end_s > self.open_from_s:
            return []
        steps = []
        carried = self._carried_f0
        index = self.next_step
        while self.step_start_s(index) < self.latest_end_s:
            observed = min(self.step_s, self.latest_end_s - self.step_start_s(index))
            step = self._make_step(index, observed, carried)
            carried = float(step.x[0])
            steps.append(step)
            index += 1
        return steps

    def restart(self, first_step: int) -> None:
        """Forget every syllable and continue at ``first_step`` (clock jumps, new utterance)."""
        self.next_step = int(first_step)
        self._pending.clear()
        self._carried_f0 = self.initial_f0_hz
        self.latest_end_s = -math.inf

    def _forget_before(self, time_s: float) -> None:
        self._pending = [s for s in self._pending if s.end_s > time_s]

    def _make_step(self, index: int, observed_s: float, carried_f0: float | None = None) -> GridStep:
        """x over ``[start, start + observed_s)`` of step ``index`` with the rules of ``prosody_on_grid``."""
        start = self.step_start_s(index)
        end = start + observed_s
        covered = 0.0
        intensity_sum = 0.0
        f0_weight = f0_sum = 0.0
        slope_weight = slope_sum = 0.0
        voiced = 0.0
        for syllable in self._pending:
            w = min(syllable.end_s, end) - max(syllable.start_s, start)
            if w <= 0.0:
                continue
            covered += w
            intensity_sum += w * syllable.mean_intensity_db
            if math.isfinite(syllable.mean_f0_hz):
                f0_weight += w
                f0_sum += w * syllable.mean_f0_hz
                voiced += w * syllable.voiced_fraction
            if math.isfinite(syllable.mean_df0_dt_hz_per_s):
                slope_weight += w
                slope_sum += w * syllable.mean_df0_dt_hz_per_s
        intensity = (intensity_sum + (observed_s - covered) * self.silence_floor) / observed_s
        carried = self._carried_f0 if carried_f0 is None else carried_f0
        f0 = f0_sum / f0_weight if f0_weight > _EPS else carried
        slope = slope_sum / slope_weight if slope_weight > _EPS else 0.0
        return GridStep(
            index=index,
            start_s=start,
            x=np.array([f0, slope, intensity]),
            speech_fraction=min(max(float(covered / observed_s), 0.0), 1.0),
            voiced_fraction=min(max(float(voiced / observed_s), 0.0), 1.0),
            observed_s=observed_s,
        )


def stream_syllables(
    grid: OnlineGrid, syllables: Iterable[Syllable], end_s: float
) -> tuple[list[GridStep], list[Verdict]]:
    """Feed syllables as a live stream would (each at its end time), then run the clock to ``end_s``.

    Returns every emitted step and each syllable's verdict: a recorded syllable list replayed exactly as
    the node would receive it (the equivalence with :func:`gesture_model.time_grid.prosody_on_grid`).
    """
    steps: list[GridStep] = []
    verdicts = []
    for syllable in syllables:
        now = syllable.end_s if math.isfinite(syllable.end_s) else grid.open_from_s
        steps += grid.advance(now)
        verdicts.append(grid.add(syllable, now))
        steps += grid.advance(now)
    steps += grid.advance(end_s)
    return steps, verdicts
