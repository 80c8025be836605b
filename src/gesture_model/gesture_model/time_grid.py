"""The common time grid of speech and motion: x_t and y_t at 3 steps per second (report sections 5.1, 6.2).

Levine (2009), section 6.2: "The signals are discretized in time with 3 time steps per second, in order to
take the largest possible steps that do not frequently overlap multiple syllables or important motion
parameter features." Section 5.1: x_t = (F0, dF0/dt, I) (the per-syllable prosody of section 4.1) and
y_t = (T, V, D, A, C) (the per-segment motion parameters of section 3.3).

Clock and steps (:class:`TimeGrid`). Times are on the *motion clock*: BVH frame 0 is 0 s. The audio clock
is ``t_audio = t_motion + audio_offset_s`` (``audio_offset_s`` = audio time of BVH frame 0; 0 for the
usual corpus where both start together). Step k covers ``[k / r, (k + 1) / r)`` s, r = steps per second,
and only whole steps that both signals cover are kept: k = ceil(max(0, -offset) r) ..
floor(min(motion end, audio end - offset) r) - 1 (with a small slack for rounded frame times).
The grid is aligned with :func:`gesture_motion.motion_parameters.parameters_on_grid`, which is reused for y_t.

How a step's x_t = (F0, dF0/dt, I) is formed (:func:`prosody_on_grid`), with w_s the overlap in seconds
of syllable s with the step and Δ = 1 / r the step length:

* I (dB): ``(sum_s w_s I_s + (Δ - sum_s w_s) I_floor) / Δ`` — the overlap-weighted mean of the syllables'
  mean intensities, the part of the step that no syllable covers counting at the *silence floor*
  ``I_floor`` (the analysis' own silence level: the recording's peak frame intensity minus
  ``ProsodyConfig.silence_threshold_db``). A silent step is exactly ``I_floor``; a half-covered step is
  halfway between, so I also measures how much of the step is speech. Never NaN.
* F0 (Hz): overlap-weighted mean of the mean F0 of the syllables that have one (voiced syllables).
  A step without any voiced syllable *carries* the F0 of the previous step (steps before the first voiced
  one take the first voiced value); if the whole sequence is unvoiced, F0 is 0. Carrying, rather than a
  zero, keeps F0 a continuous quantity a Gaussian model can use, and does not let "F0 = 0" act as a
  hidden silence label (I and ``voiced_fraction`` already say it). Never NaN.
* dF0/dt (Hz/s): overlap-weighted mean over the syllables that have one; 0 when none does (no pitch
  movement is observed). Never NaN.
* alongside x, not part of it: ``speech_fraction`` = sum_s w_s / Δ and ``voiced_fraction`` = sum over voiced
  syllables of w_s * (syllable voiced fraction) / Δ, both in [0, 1], so a model or an evaluation can tell
  filled steps from measured ones.

y_t (:func:`motion_on_grid`): the parameters of the segment containing the step's centre
(``method="centre"``, default) or the overlap-weighted mean of the log parameters of the segments the step
overlaps (``method="overlap"``), via :func:`gesture_motion.motion_parameters.parameters_on_grid`. Segments
tile the recording, so every step has a value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gesture_motion.motion_parameters import GridMethod, MotionParameters, parameters_on_grid
from gesture_motion.segmentation import Segment

#: the report's grid (section 6.2)
DEFAULT_STEPS_PER_SECOND = 3.0
_EPS = 1e-9
#: default slack in seconds when deciding whether a step is whole (see :func:`common_grid`)
DEFAULT_SLACK_S = 1e-4


@dataclass(frozen=True)
class TimeGrid:
    """Steps ``first_step .. first_step + n_steps - 1`` of length 1 / ``steps_per_second`` on the motion clock."""

    steps_per_second: float
    first_step: int
    n_steps: int
    #: audio time of motion time 0
    audio_offset_s: float = 0.0

    @property
    def step_s(self) -> float:
        return 1.0 / self.steps_per_second

    @property
    def starts_s(self) -> np.ndarray:
        """(S,) step start times, motion clock."""
        return (self.first_step + np.arange(self.n_steps)) / self.steps_per_second

    @property
    def audio_starts_s(self) -> np.ndarray:
        """(S,) step start times, audio clock."""
        return self.starts_s + self.audio_offset_s


def common_grid(
    motion_duration_s: float,
    audio_duration_s: float,
    audio_offset_s: float = 0.0,
    steps_per_second: float = DEFAULT_STEPS_PER_SECOND,
    slack_s: float = DEFAULT_SLACK_S,
) -> TimeGrid:
    """The whole steps covered by both the motion [0, motion end) and the audio (see module docstring).

    A step counts as covered when it is short of coverage by at most ``slack_s``: BVH files print
    "Frame Time" to a few digits (GENEA: 0.03333), so 120 frames "last" 3.9996 s; the corpus passes half a
    frame.
    """
    if not (steps_per_second > 0 and math.isfinite(steps_per_second)):
        raise ValueError(f"steps_per_second must be a positive number, got {steps_per_second}")
    if not (motion_duration_s >= 0 and audio_duration_s >= 0):
        raise ValueError(f"durations must be >= 0, got motion {motion_duration_s} s, audio {audio_duration_s} s")
    start = max(0.0, -audio_offset_s)
    end = min(motion_duration_s, audio_duration_s - audio_offset_s)
    if not slack_s >= 0:
        raise ValueError(f"slack_s must be >= 0, got {slack_s}")
    first = math.ceil((start - slack_s) * steps_per_second)
    last = math.floor((end + slack_s) * steps_per_second)
    return TimeGrid(float(steps_per_second), first, max(last - first, 0), float(audio_offset_s))


@dataclass(frozen=True)
class SyllableTable:
    """Per-syllable prosody as arrays (seconds on the *audio* clock; NaN where undefined)."""

    start_s: np.ndarray
    end_s: np.ndarray
    mean_f0_hz: np.ndarray
    mean_df0_dt_hz_per_s: np.ndarray
    mean_intensity_db: np.ndarray
    voiced_fraction: np.ndarray

    def __post_init__(self) -> None:
        n = np.asarray(self.start_s).shape
        for name in ("start_s", "end_s", "mean_f0_hz", "mean_df0_dt_hz_per_s", "mean_intensity_db",
                     "voiced_fraction"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim != 1 or value.shape != n:
                raise ValueError(f"SyllableTable.{name}: expected shape {n}, got {value.shape}")
            object.__setattr__(self, name, value)
        if np.any(self.end_s < self.start_s):
            raise ValueError("SyllableTable: a syllable ends before it starts")
        if not np.all(np.isfinite(self.mean_intensity_db)):
            raise ValueError("SyllableTable.mean_intensity_db must be finite")

    def __len__(self) -> int:
        return int(self.start_s.size)

    @classmethod
    def from_syllables(cls, syllables: Sequence[object]) -> SyllableTable:
        """From objects with the attributes of :class:`prosody_audio.stream.Syllable`."""
        def column(name: str) -> np.ndarray:
            return np.array([float(getattr(s, name)) for s in syllables], dtype=float)

        return cls(column("start_s"), column("end_s"), column("mean_f0_hz"), column("mean_df0_dt_hz_per_s"),
                   column("mean_intensity_db"), column("voiced_fraction"))

    def as_arrays(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in ("start_s", "end_s", "mean_f0_hz", "mean_df0_dt_hz_per_s",
                                                       "mean_intensity_db", "voiced_fraction")}


@dataclass(frozen=True)
class ProsodyGrid:
    """x_t of section 5.1 on a grid, and how much of each step was measured."""

    #: (S, 3) columns F0 (Hz), dF0/dt (Hz/s), I (dB)
    x: np.ndarray
    #: (S,) fraction of the step covered by syllables
    speech_fraction: np.ndarray
    #: (S,) fraction of the step that is voiced speech
    voiced_fraction: np.ndarray


#: column names of x_t, in order
X_COLUMNS: tuple[str, ...] = ("f0_hz", "df0_dt_hz_per_s", "intensity_db")


def _overlaps(starts: np.ndarray, step_s: float, table: SyllableTable) -> np.ndarray:
    """(S, N) seconds of overlap of each step [starts, starts + step) with each syllable."""
    ends = np.minimum(table.end_s[None, :], starts[:, None] + step_s)
    return np.clip(ends - np.maximum(table.start_s[None, :], starts[:, None]), 0.0, None)


def prosody_on_grid(table: SyllableTable, grid: TimeGrid, silence_floor_db: float) -> ProsodyGrid:
    """x_t = (F0, dF0/dt, I) per step from per-syllable prosody; the rules are in the module docstring."""
    if not math.isfinite(silence_floor_db):
        raise ValueError(f"silence_floor_db must be finite, got {silence_floor_db}")
    step = grid.step_s
    starts = grid.audio_starts_s  # syllables are on the audio clock
    n = grid.n_steps
    w = _overlaps(starts, step, table)
    covered = w.sum(axis=1)
    intensity = (w @ table.mean_intensity_db + (step - covered) * silence_floor_db) / step

    has_f0 = np.isfinite(table.mean_f0_hz)
    w_f0 = w[:, has_f0]
    f0_weight = w_f0.sum(axis=1)
    f0 = np.full(n, np.nan)
    voiced_steps = f0_weight > _EPS
    f0[voiced_steps] = (w_f0[voiced_steps] @ table.mean_f0_hz[has_f0]) / f0_weight[voiced_steps]
    f0 = _carry(f0)

    has_slope = np.isfinite(table.mean_df0_dt_hz_per_s)
    w_slope = w[:, has_slope]
    slope_weight = w_slope.sum(axis=1)
    slope = np.zeros(n)
    sloped = slope_weight > _EPS
    slope[sloped] = (w_slope[sloped] @ table.mean_df0_dt_hz_per_s[has_slope]) / slope_weight[sloped]

    voiced_fraction = (w_f0 @ np.nan_to_num(table.voiced_fraction[has_f0])) / step
    x = np.stack([f0, slope, intensity], axis=1) if n else np.zeros((0, 3))
    return ProsodyGrid(x, np.clip(covered / step, 0.0, 1.0), np.clip(voiced_fraction, 0.0, 1.0))


def _carry(values: np.ndarray) -> np.ndarray:
    """NaNs replaced by the previous finite value; leading NaNs by the first finite one; all-NaN -> 0."""
    finite = np.flatnonzero(np.isfinite(values))
    if finite.size == 0:
        return np.zeros_like(values)
    index = np.maximum.accumulate(np.where(np.isfinite(values), np.arange(values.size), -1))
    index[index < 0] = finite[0]
    return values[index]


def motion_on_grid(
    segments: Sequence[Segment],
    parameters: Sequence[MotionParameters],
    grid: TimeGrid,
    method: GridMethod = "centre",
) -> np.ndarray:
    """(S, 5) y_t = (T, V, D, A, C) on the grid's steps (see module docstring)."""
    end_step = grid.first_step + grid.n_steps
    _, values = parameters_on_grid(segments, parameters, end_step / grid.steps_per_second, grid.steps_per_second,
                                   method)
    y = values[grid.first_step : end_step]
    if y.shape[0] != grid.n_steps or np.isnan(y).any():
        missing = int(np.isnan(y).any(axis=1).sum()) + grid.n_steps - y.shape[0]
        raise ValueError(f"{missing} grid steps are not covered by any motion segment "
                         f"(segments end at {max((s.end_s for s in segments), default=0.0):.3f} s, "
                         f"grid ends at {end_step / grid.steps_per_second:.3f} s)")
    return y
