"""Choosing the next segment: parameter cost, successor cost, greedy and stochastic selection.

Levine (2009), section 7.2. Given predicted parameters y_t, ..., y_{t+n} of the horizon, with prefix
sums ``P_i = sum_{j=t}^{t+i} y_j``, a candidate segment s of length ``l_s`` (in horizon steps) with
parameters ``Y_s`` starting where the previous segment ends (step ``t'``) costs

    C(Y_s, l_s, t') = || Y_s - (P_{t'+l_s} - P_{t'}) / l_s ||^2                  (section 7.2)

i.e. the squared difference between the segment's parameters and the average prediction over the
steps it would cover. Conventions here:

* ``P`` is the *exclusive* prefix sum, ``P(0) = 0``, ``P(k) = y_0 + ... + y_{k-1}``, and is linearly
  interpolated between integers: that is the exact integral of the piecewise-constant prediction, so
  fractional segment lengths and start times (segments rarely last a whole number of 1/3-s steps)
  average exactly the part of each step they overlap.
* Beyond the horizon (or before its first step) the first/last step's prediction is held constant.
* Each parameter dimension is divided by the library's standard deviation of that parameter before the
  squared norm, and the sum is divided by the number of dimensions (so C is a mean squared z-score).

Total cost of inserting j after the current segment i (section 7.2: "a weighted sum of these two"):

    cost_j = w_smooth * S_ij / median(S) + w_param * C_j

with S from :class:`motion_planner.segment_distance.SegmentDistance` (median over the library, so both
terms are dimensionless; defaults w_smooth = w_param = 1). With no current segment S is left out.

Two terms the report does not have, both zero when their weight is (the report's selector):

* *recency* (as motion-matching systems avoid replaying the clip they just played): the last
  ``recent_window`` segments played are excluded while at least one other candidate remains, and every
  candidate j pays ``w_recent * max_r max(0, 1 - D(r, j) / D_median)`` over those recent segments r, so
  near-copies of a segment just played (same start pose, dynamics and length) cost up to ``w_recent``
  more and segments at the library's median distance or further cost nothing extra;
* *stroke timing*, only when the caller asks for a stroke at time ``stroke_at`` (an emphasised
  syllable): each candidate's stroke is its hands' speed peak (:func:`stroke_offsets`; the planner replaces it
  by the speed peak of the robot's arm joints, :func:`joint_stroke_summary`, through
  :meth:`SegmentSelector.use_strokes`), and it pays
  ``w_stroke * (max(0, start + offset_j - stroke_at) / stroke_tolerance_s)^2``, so segments whose peak
  lands more than ``stroke_tolerance_s`` late cost more than ``w_stroke``.

Selection: greedy argmin, or (section 8.1's proposed improvement, "stochastic selection of the
appropriate gesture by using the output mean and covariance ... as a distribution over the
candidates") seeded sampling among the ``k_best`` cheapest candidates with probabilities
``softmax(-(cost - min cost) / tau)``, ``tau = temperature * u`` where ``u`` is the horizon's mean
normalised variance ``mean((sigma_h / sigma_library)^2)`` over the steps the cheapest candidate would
cover. A confident horizon (u -> 0) gives the greedy choice; an uncertain one spreads the choice over
candidates whose cost differences are within the prediction's own uncertainty.
Cost: O(N) numpy per decision (``np.argpartition`` for the k best).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from motion_planner.segment_distance import SegmentDistance
from motion_planner.segment_library import PARAMETER_NAMES, SegmentLibrary


@cache
def _blas_controller() -> Any:
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:  # pragma: no cover - threadpoolctl comes with scikit-learn
        return None
    return ThreadpoolController()


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Run the O(N) row products on one BLAS thread.

    Multi-threaded OpenBLAS on matrix-vector products this small spins its threads; on a loaded
    machine (load 12 on 2 cores) a 10,000-segment decision took 62 ms with 2 BLAS threads and 3.5 ms
    with one. The limit costs about 7 us (threadpoolctl, built once).
    """
    controller = _blas_controller()
    if controller is None:
        yield
        return
    with controller.limit(limits=1, user_api="blas"):
        yield


class HorizonError(ValueError):
    """A horizon is malformed (shape, non-finite values, step period)."""


@dataclass(frozen=True)
class Horizon:
    """Predicted parameters for steps ``k = 0..H-1`` covering ``[first_step_time + k*step_period, +step_period)``."""

    means: np.ndarray
    stddevs: np.ndarray
    first_step_time: float
    step_period: float

    def __post_init__(self) -> None:
        means = np.asarray(self.means, dtype=float)
        stddevs = np.asarray(self.stddevs, dtype=float)
        dims = len(PARAMETER_NAMES)
        if means.ndim != 2 or means.shape[1] != dims or means.shape[0] < 1:
            raise HorizonError(f"horizon means: expected (steps >= 1, {dims}) in order {PARAMETER_NAMES}, "
                               f"got {means.shape}")
        if stddevs.shape != means.shape:
            raise HorizonError(f"horizon stddevs: expected {means.shape} like the means, got {stddevs.shape}")
        if not np.all(np.isfinite(means)):
            raise HorizonError("horizon means contain nan or inf")
        if not np.all(np.isfinite(stddevs)) or np.any(stddevs < 0):
            raise HorizonError("horizon stddevs must be finite and non-negative")
        if not (math.isfinite(self.step_period) and self.step_period > 0):
            raise HorizonError(f"horizon step_period must be a positive number of seconds, got {self.step_period}")
        if not math.isfinite(self.first_step_time):
            raise HorizonError(f"horizon first_step_time must be finite, got {self.first_step_time}")
        object.__setattr__(self, "means", means)
        object.__setattr__(self, "stddevs", stddevs)

    @property
    def n_steps(self) -> int:
        return int(self.means.shape[0])

    @property
    def end_time(self) -> float:
        return self.first_step_time + self.n_steps * self.step_period

    def step_of(self, time_s: float) -> float:
        """Fractional step index of a time."""
        return (time_s - self.first_step_time) / self.step_period

    def value_at(self, time_s: float) -> np.ndarray:
        """(5,) predicted parameters of the step covering ``time_s`` (the first/last step outside the horizon)."""
        return np.asarray(self.means[min(max(math.floor(self.step_of(time_s)), 0), self.n_steps - 1)])


def stroke_offsets(library: SegmentLibrary) -> np.ndarray:
    """(N,) seconds from each segment's first frame to its stroke: the frame where the faster hand's speed
    (finite differences of ``hand_positions``) peaks."""
    return stroke_summary(library)[0]


def stroke_summary(library: SegmentLibrary) -> tuple[np.ndarray, np.ndarray]:
    """(N,) seconds to each segment's stroke (:func:`stroke_offsets`) and (N,) the faster hand's speed there
    (library units per second)."""
    def faster_hand(hands: np.ndarray) -> np.ndarray:
        step = np.diff(hands, axis=0).reshape(len(hands) - 1, -1, 3)
        return np.asarray(np.linalg.norm(step, axis=-1).max(axis=-1))  # the faster hand, per frame step

    return _speed_peaks(library, library.hand_positions, faster_hand, 1)


def joint_stroke_summary(library: SegmentLibrary, joint_positions: np.ndarray,
                         smoothing_s: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """(N,) seconds from each segment's first frame to its stroke and (N,) the speed there (rad/s): the stroke
    is where the norm of the joint velocities peaks, ``joint_positions`` (F, J) being the angles of every
    library frame (e.g. a robot's arm joints as the planner maps the segments), the speed averaged over
    ``smoothing_s`` (the behaviour benchmark's stroke: a peak of the arm speed smoothed over 0.05 s)."""
    positions = np.asarray(joint_positions, dtype=float)
    frames = len(library.world_rotations)
    if positions.ndim != 2 or positions.shape[0] != frames:
        raise ValueError(f"joint_positions: expected ({frames} frames, joints), got {positions.shape}")

    def joint_speed(angles: np.ndarray) -> np.ndarray:
        return np.asarray(np.linalg.norm(np.diff(angles, axis=0), axis=-1))

    return _speed_peaks(library, positions, joint_speed, max(1, round(smoothing_s / library.frame_time)))


def _speed_peaks(library: SegmentLibrary, frames: np.ndarray, step_speed: Callable[[np.ndarray], np.ndarray],
                 width: int) -> tuple[np.ndarray, np.ndarray]:
    """Per segment: the time (s from its first frame) and height (per second) of the peak of ``step_speed`` of
    its rows of ``frames`` (one value per frame step), averaged over ``width`` steps."""
    offsets = np.zeros(library.n_segments)
    speeds = np.zeros(library.n_segments)
    for i, (start, count) in enumerate(zip(library.frame_start, library.frame_count, strict=True)):
        if count < 2:
            continue
        speed = step_speed(frames[start : start + count])
        w = min(width, len(speed))
        smooth = np.convolve(speed, np.ones(w) / w, mode="valid")  # value k averages steps k .. k + w - 1
        peak = int(np.argmax(smooth))
        offsets[i] = (peak + (w - 1) / 2 + 0.5) * library.frame_time
        speeds[i] = float(smooth[peak]) / library.frame_time
    return offsets, speeds


def prefix_sums(values: np.ndarray) -> np.ndarray:
    """Exclusive prefix sums P (H + 1, D): ``P[0] = 0``, ``P[k] = sum_{m<k} values[m]`` (section 7.2's P)."""
    return np.vstack([np.zeros((1, values.shape[1])), np.cumsum(values, axis=0)])


def prefix_lines(values: np.ndarray) -> np.ndarray:
    """(H, D) offsets c_k of P on step k's interval: ``P(e) = c_k + e y_k`` with ``c_k = P[k] - k y_k``.

    Using k = 0 for e < 0 and k = H - 1 for e > H holds the first and last prediction constant there.
    """
    return np.asarray(prefix_sums(values)[:-1] - np.arange(values.shape[0])[:, None] * values)


def parameter_cost(
    segment_parameters: np.ndarray,
    segment_lengths_steps: np.ndarray,
    horizon_means: np.ndarray,
    start_step: float,
    parameter_scale: np.ndarray | None = None,
) -> np.ndarray:
    """C(Y_s, l_s, t') of section 7.2 for N candidates: (N,) mean squared (scaled) difference.

    ``segment_parameters`` (N, D), ``segment_lengths_steps`` (N,) in horizon steps (fractional allowed),
    ``start_step`` = t' (fractional allowed), ``parameter_scale`` (D,) divides each dimension.
    float32 parameters and lengths are computed in float32 (the selector's 10,000-segment path: every
    operation here reads or writes the N x D arrays, so their width is the cost); anything else in float64.
    """
    params = np.asarray(segment_parameters)
    dtype = np.float32 if params.dtype == np.float32 else np.float64
    values = np.asarray(horizon_means, dtype=float)
    if parameter_scale is not None:  # C is linear in y, so scaling y and Y_s alike is scaling the difference
        scale = np.asarray(parameter_scale, dtype=float)
        values = values / scale
        params = params / scale.astype(dtype)
    n_steps, dims = values.shape
    # one row per parameter, segments along it (no copy when the caller keeps Y transposed, as the
    # selector does): every operation below then streams contiguous (N,) rows
    params_t = np.ascontiguousarray(params.T, dtype=dtype)
    # (P(e) - P(t')) / l with P(e) = c_k + e y_k (prefix_lines): one gather of [c_k - P(t'), y_k] per segment
    lines = prefix_lines(values)
    k_start = min(max(math.floor(start_step), 0), n_steps - 1)
    p_start = lines[k_start] + start_step * values[k_start]  # P(t')
    table_t = np.ascontiguousarray(np.concatenate([lines - p_start, values], axis=1).T, dtype=dtype)
    lengths = np.maximum(np.asarray(segment_lengths_steps, dtype=dtype), dtype(1e-6))
    ends = lengths + dtype(start_step)
    k = np.clip(np.floor(ends), 0, n_steps - 1).astype(np.intp)
    gathered = np.take(table_t, k, axis=1)  # (2D, N)
    diff = gathered[:dims]
    diff += ends * gathered[dims:]
    diff /= lengths
    np.subtract(params_t, diff, out=diff)
    diff *= diff
    return np.asarray(diff.sum(axis=0) / dims)


@dataclass(frozen=True)
class Selection:
    """The outcome of one decision."""

    index: int
    cost: float
    parameter_cost: float
    successor_cost: float
    #: candidates considered by stochastic selection and their probabilities (greedy: the one chosen, 1.0)
    candidates: np.ndarray
    probabilities: np.ndarray


class SegmentSelector:
    """Section 7.2's selection of the next segment (greedy or seeded stochastic, see the module docstring).

    Parameters
    ----------
    smoothness_weight, parameter_weight:
        w_smooth and w_param of the total cost.
    stochastic:
        sample among the ``k_best`` instead of taking the argmin.
    temperature:
        multiplies the horizon's mean normalised variance to give the softmax temperature tau.
    seed:
        seed of the sampler (numpy Generator).
    repeat_penalty:
        added to the cost of playing the current segment again right after itself.
    recent_window, recent_weight:
        the recency term (module docstring): how many of the last segments played are excluded, and
        w_recent of the penalty on near-copies of them. ``recent_window=0`` turns both off.
    stroke_weight, stroke_tolerance_s:
        w_stroke and the lateness scale of the stroke-timing term (used when ``select`` gets ``stroke_at``).
    precompute_max_segments:
        libraries up to this size precompute the full successor matrix ``successor_matrix_``.
    """

    def __init__(self, library: SegmentLibrary, distance: SegmentDistance | None = None,
                 smoothness_weight: float = 1.0, parameter_weight: float = 1.0, stochastic: bool = False,
                 k_best: int = 8, temperature: float = 1.0, seed: int | None = None,
                 repeat_penalty: float = 1.0, recent_window: int = 8, recent_weight: float = 1.0,
                 stroke_weight: float = 1.0, stroke_tolerance_s: float = 0.2,
                 precompute_max_segments: int = 2000) -> None:
        if smoothness_weight < 0 or parameter_weight < 0:
            raise ValueError(f"weights must be >= 0, got {smoothness_weight}, {parameter_weight}")
        if k_best < 1:
            raise ValueError(f"k_best must be >= 1, got {k_best}")
        if not temperature >= 0:
            raise ValueError(f"temperature must be >= 0, got {temperature}")
        if recent_window < 0 or not recent_weight >= 0 or not stroke_weight >= 0:
            raise ValueError(f"recent_window, recent_weight and stroke_weight must be >= 0, got {recent_window}, "
                             f"{recent_weight}, {stroke_weight}")
        if not stroke_tolerance_s > 0:
            raise ValueError(f"stroke_tolerance_s must be > 0 s, got {stroke_tolerance_s}")
        self.library = library
        self.distance = distance or SegmentDistance(library)
        self.smoothness_weight = smoothness_weight
        self.parameter_weight = parameter_weight
        self.stochastic = stochastic
        self.k_best = k_best
        self.temperature = temperature
        self.repeat_penalty = repeat_penalty
        self.recent_window = int(recent_window)
        self.recent_weight = float(recent_weight)
        self.stroke_weight = float(stroke_weight)
        self.stroke_tolerance_s = float(stroke_tolerance_s)
        #: (N,) seconds from each segment's start to its stroke (the hands' speed peak unless use_strokes gives
        #: another), and that speed's rank among the library's strokes in [0, 1] (1: the fastest)
        self.stroke_offsets_s, self.stroke_speed_rank = np.zeros(0), np.zeros(0)
        self.use_strokes(*stroke_summary(library))
        self._distance_rows: dict[int, np.ndarray] = {}  # D rows of recently played segments
        self.rng = np.random.default_rng(seed)
        std = library.parameters.std(axis=0)
        self.parameter_scale = np.where(std > 1e-9, std, 1.0)
        # Y_s / sigma in float32: the horizon is scaled by the same sigma per decision (parameter_cost)
        # kept as (D, N): parameter_cost works on one row per parameter
        self._scaled_params_t = np.ascontiguousarray((library.parameters / self.parameter_scale).T, dtype=np.float32)
        self._durations = library.duration_s.astype(float)
        self._lengths_period = 0.0
        self._lengths_steps = self._durations
        # median of S over random pairs, from the distance's own median (S is a sum of two D terms)
        self.successor_scale = 2.0 * self.distance.median_distance
        # small libraries keep the whole S (float32, N^2); large ones compute the current row in O(N)
        self.successor_matrix_ = (self.distance.successor_matrix() if library.n_segments <= precompute_max_segments
                                  else None)

    def use_strokes(self, offsets_s: np.ndarray, speeds: np.ndarray) -> None:
        """Each segment's stroke from now on: (N,) seconds from its start and (N,) its speed (ranked, any unit),
        e.g. :func:`joint_stroke_summary` of the robot's arm joints in place of the hands' default."""
        offsets, speeds = np.asarray(offsets_s, dtype=float), np.asarray(speeds, dtype=float)
        n = self.library.n_segments
        if offsets.shape != (n,) or speeds.shape != (n,):
            raise ValueError(f"strokes: expected ({n},) offsets and speeds, got {offsets.shape} and {speeds.shape}")
        self.stroke_offsets_s = offsets
        self.stroke_speed_rank = np.argsort(np.argsort(speeds)) / max(n - 1, 1) if n else speeds

    def costs(self, current: int | None, horizon: Horizon, start_time: float, recent: Sequence[int] = (),
              stroke_at: float | None = None, stroke_entry_s: float | None = None,
              calmer_than: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(total, parameter, successor) cost of every segment as the next one, starting at ``start_time``.

        ``recent``: segments played lately, oldest first (the recency term uses the last
        ``recent_window``); ``stroke_at``: ask for a stroke at that time (the stroke-timing term);
        ``stroke_entry_s``: each candidate is entered at most that long before its stroke (part-way), so its
        stroke comes at ``start_time + min(offset, stroke_entry_s)``, and the faster strokes cost less;
        ``calmer_than``: a segment just struck (the hold after a beat): candidates whose stroke is faster than
        its pay ``stroke_weight``."""
        start_step = horizon.step_of(start_time)
        if self._lengths_period != horizon.step_period:
            self._lengths_steps = (self._durations / horizon.step_period).astype(np.float32)
            self._lengths_period = horizon.step_period
        lengths = self._lengths_steps
        param = parameter_cost(self._scaled_params_t.T, lengths, horizon.means / self.parameter_scale, start_step)
        if current is None or self.smoothness_weight == 0:
            succ = np.zeros_like(param)
        else:
            row = (self.successor_matrix_[int(current)] if self.successor_matrix_ is not None
                   else self.distance.successor_row(int(current)))
            succ = row / self.successor_scale
        total = self.smoothness_weight * succ + self.parameter_weight * param
        if current is not None and len(total) > 1:
            total[int(current)] += self.repeat_penalty  # the same gesture twice in a row looks mechanical
        if self.recent_window > 0 and len(recent) > 0:
            self._add_recency(total, list(recent)[-self.recent_window:])
        if stroke_at is not None and self.stroke_weight > 0:
            offsets = (self.stroke_offsets_s if stroke_entry_s is None
                       else np.minimum(self.stroke_offsets_s, stroke_entry_s))
            late = np.maximum(start_time + offsets - stroke_at, 0.0) / self.stroke_tolerance_s
            total += self.stroke_weight * late * late
            if stroke_entry_s is not None:  # a beat on a loud syllable: the faster strokes
                slow = 1.0 - self.stroke_speed_rank
                total += self.stroke_weight * slow * slow
        if calmer_than is not None and self.stroke_weight > 0:
            total[self.stroke_speed_rank > self.stroke_speed_rank[int(calmer_than)]] += self.stroke_weight
        return total, param, succ

    def _add_recency(self, total: np.ndarray, recent: list[int]) -> None:
        """The recency term, in place: near-copies of ``recent`` pay up to ``recent_weight``, and the recent
        segments themselves are excluded while another candidate remains."""
        if self.recent_weight > 0:
            similarity = np.zeros(len(total))
            for index in set(recent):
                similarity = np.maximum(similarity, 1.0 - self._distance_row(index) / self.distance.median_distance)
            total += self.recent_weight * similarity
        excluded = np.unique(np.asarray(recent, dtype=np.intp))
        if len(excluded) < len(total):
            total[excluded] = np.inf

    def _distance_row(self, index: int) -> np.ndarray:
        """D(index, j) for every j, kept for the segments played lately (computed once per segment)."""
        row = self._distance_rows.get(index)
        if row is None:
            if len(self._distance_rows) >= 4 * max(self.recent_window, 1):
                self._distance_rows.pop(next(iter(self._distance_rows)))  # the oldest entry
            row = self._distance_rows[index] = self.distance.distance_row(index).astype(float)
        return row

    def horizon_uncertainty(self, horizon: Horizon, start_time: float, length_s: float) -> float:
        """Mean normalised variance ``(sigma_h / sigma_library)^2`` over the steps of ``[start, start+length)``."""
        start = horizon.step_of(start_time)
        first = int(np.clip(math.floor(start), 0, horizon.n_steps - 1))
        last = int(np.clip(math.ceil(start + max(length_s / horizon.step_period, 1e-6)), first + 1, horizon.n_steps))
        z = horizon.stddevs[first:last] / self.parameter_scale
        return float(np.mean(z * z))

    def select(self, current: int | None, horizon: Horizon, start_time: float, recent: Sequence[int] = (),
               stroke_at: float | None = None, stroke_entry_s: float | None = None,
               calmer_than: int | None = None) -> Selection:
        """The next segment after ``current`` (None at the start), to begin at ``start_time`` (horizon clock);
        ``recent``, ``stroke_at``, ``stroke_entry_s`` and ``calmer_than`` as in :meth:`costs`."""
        with single_threaded_blas():
            total, param, succ = self.costs(current, horizon, start_time, recent, stroke_at, stroke_entry_s,
                                            calmer_than)
        n = len(total)
        if not self.stochastic or n == 1:
            best = int(np.argmin(total))
            return Selection(best, float(total[best]), float(param[best]), float(succ[best]),
                             np.array([best]), np.array([1.0]))
        k = min(self.k_best, n)
        candidates = np.argpartition(total, k - 1)[:k]
        candidates = candidates[np.argsort(total[candidates])]
        tau = self.temperature * self.horizon_uncertainty(horizon, start_time, float(self._durations[candidates[0]]))
        if tau <= 1e-12:
            probabilities = np.zeros(k)
            probabilities[0] = 1.0
        else:
            logits = -(total[candidates] - total[candidates[0]]) / tau
            probabilities = np.exp(logits - logits.max())
            probabilities /= probabilities.sum()
        choice = int(candidates[self.rng.choice(k, p=probabilities)])
        return Selection(choice, float(total[choice]), float(param[choice]), float(succ[choice]), candidates,
                         probabilities)
