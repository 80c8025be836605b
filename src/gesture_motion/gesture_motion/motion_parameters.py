"""The five motion parameters of a gesture-phase segment (report section 3.3) and their time grid.

Levine (2009), section 3.3, from the hand positions p_i (a 6-D vector: left hand x, y, z, right hand
x, y, z, in metres) at times t_1..t_n of one segment:

* temporal extent      T = t_n - t_1                                        -> ``temporal_extent_s``
* displacement         D = log || max_{i in [2, n]} p_i - p_1 ||             -> ``log_displacement``
* velocity             V = log || 1/n sum_{i=2}^n v_i ||                     -> ``log_velocity``
* acceleration         A = log || 1/n sum_{i=2}^n a_i ||                     -> ``log_acceleration``
* curvature            C = log || 1/n sum_{i=2}^n v_i x a_i ||               -> ``log_curvature``

with finite differences v_i = (p_i - p_{i-1}) / (t_i - t_{i-1}) and a_i = (v_i - v_{i-1}) / (t_i - t_{i-1}).
How each is read here:

* "max_i p_i - p_1" is read as the displacement of maximum norm, max_i ||p_i - p_1|| (a max of vectors
  is otherwise undefined).
* the "1/n sum" is taken as the mean over the terms that exist: n-1 velocities (i = 2..n) and n-2
  accelerations and cross products (i = 3..n; a_2 would need v_1).
* v x a of 6-D vectors is the 3-D cross product of each hand, the two concatenated into 6-D.
* ``reading="printed"`` takes the norm of the *mean vector*, as printed. Note that the mean velocity
  then telescopes to the net displacement over the duration, (p_n - p_1) / (t_n - t_2) — a beat that
  returns to its start has V near log(floor) however fast it was — and the mean acceleration likewise
  to (v_n - v_2) / (t_n - t_3). ``reading="magnitude"`` takes the mean of the norms (mean speed, mean
  acceleration magnitude, mean |v x a|), the "average speed" the text around the formulas speaks of.
* log(0) is guarded: every log is taken of max(x, ``log_floor``), default 1e-6 (SI units: m, m/s, m/s^2,
  m^2/s^3), far below anything a moving hand produces; still segments read log(1e-6) = -13.8. Such a
  sentinel is an artefact in training data (it sits far below every real value and costs an HMM a state);
  with ``log_floor=None`` an undefined parameter is NaN instead, and :func:`merge_undefined_segments` (used by
  the corpus build) merges a segment with an undefined parameter into its neighbour.

:meth:`MotionParameters.as_array` orders them as the report's output vector of section 5.1,
y_t = (T, V, D, A, C) — note V before D. :func:`parameters_on_grid` puts per-segment parameters on the
report's common time grid of 3 steps per second (section 6.2).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
from scipy.ndimage import gaussian_filter1d

from gesture_motion.bvh import BvhMotion
from gesture_motion.kinematics import forward_kinematics, hand_positions, report_angular_velocities
from gesture_motion.segmentation import GesturePhaseSegmenter, Segment, motion_energy
from gesture_motion.skeleton import ResolvedSkeleton, SkeletonMap

Reading = Literal["printed", "magnitude"]
GridMethod = Literal["centre", "overlap"]

#: floor applied before every logarithm (SI units), see the module docstring
DEFAULT_LOG_FLOOR = 1e-6


@dataclass(frozen=True)
class MotionParameters:
    """The five parameters of section 3.3 for one segment (natural logs of SI quantities)."""

    #: T: t_n - t_1, seconds
    temporal_extent_s: float
    #: D: log of the maximum displacement of the hands from the first pose, log m
    log_displacement: float
    #: V: log of the mean velocity (norm of the mean vector, or mean of norms), log m/s
    log_velocity: float
    #: A: log of the mean acceleration, log m/s^2
    log_acceleration: float
    #: C: log of the mean v x a ("curvature"), log m^2/s^3
    log_curvature: float

    #: field order of :meth:`as_array`: y_t = (T, V, D, A, C) of section 5.1
    ARRAY_ORDER: ClassVar[tuple[str, ...]] = (
        "temporal_extent_s",
        "log_velocity",
        "log_displacement",
        "log_acceleration",
        "log_curvature",
    )

    def as_array(self) -> np.ndarray:
        """(5,) array in the report's order y_t = (T, V, D, A, C) (section 5.1)."""
        return np.array([getattr(self, name) for name in self.ARRAY_ORDER], dtype=float)

    @classmethod
    def from_array(cls, values: np.ndarray | Sequence[float]) -> MotionParameters:
        """Inverse of :meth:`as_array` (input in the order T, V, D, A, C)."""
        array = np.asarray(values, dtype=float)
        if array.shape != (5,):
            raise ValueError(f"expected 5 values (T, V, D, A, C), got shape {array.shape}")
        return cls(**{name: float(v) for name, v in zip(cls.ARRAY_ORDER, array, strict=True)})


def _cross_per_point(v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Cross product of each consecutive 3-D block (one block per hand), concatenated."""
    m = v.shape[1] // 3
    return np.cross(v.reshape(-1, m, 3), a.reshape(-1, m, 3)).reshape(-1, 3 * m)


def _log(value: float, floor: float | None) -> float:
    if floor is None:
        return math.log(value) if value > 0 else math.nan
    return math.log(max(value, floor))


def compute_motion_parameters(
    positions: np.ndarray,
    times: np.ndarray | float,
    reading: Reading = "printed",
    log_floor: float | None = DEFAULT_LOG_FLOOR,
) -> MotionParameters:
    """The section-3.3 parameters of one segment (``log_floor`` None: NaN where a quantity is 0 or undefined).

    ``positions``: (n, 3m) positions of m points (m = 2 hands: 6 columns), metres.
    ``times``: (n,) sample times in seconds, or the constant frame time.
    With n = 1 every log is at the floor and T = 0; with n = 2, A and C are at the floor.
    """
    if reading not in ("printed", "magnitude"):
        raise ValueError(f"reading must be 'printed' or 'magnitude', got {reading!r}")
    if log_floor is not None and not log_floor > 0:
        raise ValueError(f"log_floor must be positive, got {log_floor}")
    p = np.asarray(positions, dtype=float)
    if p.ndim != 2 or p.shape[1] == 0 or p.shape[1] % 3 != 0 or p.shape[0] == 0:
        raise ValueError(f"positions must be (n >= 1, 3m) with 3-D points side by side, got shape {p.shape}")
    n = p.shape[0]
    if np.isscalar(times):
        dt_value = float(times)  # type: ignore[arg-type]
        if not dt_value > 0:
            raise ValueError(f"frame time must be positive, got {dt_value}")
        t = np.arange(n) * dt_value
    else:
        t = np.asarray(times, dtype=float)
        if t.shape != (n,):
            raise ValueError(f"times must have one entry per position ({n}), got shape {t.shape}")
        if n > 1 and not np.all(np.diff(t) > 0):
            raise ValueError("times must be strictly increasing")
    if not np.all(np.isfinite(p)):
        raise ValueError("positions contain nan or inf")

    temporal_extent = float(t[-1] - t[0])
    displacement = float(np.max(np.linalg.norm(p[1:] - p[0], axis=1))) if n > 1 else 0.0
    dt = np.diff(t)[:, None]
    v = np.diff(p, axis=0) / dt  # v_2..v_n
    a = np.diff(v, axis=0) / dt[1:]  # a_3..a_n
    va = _cross_per_point(v[1:], a)  # v_i x a_i, i = 3..n

    def mean_norm(x: np.ndarray) -> float:
        if len(x) == 0:
            return 0.0
        if reading == "printed":
            return float(np.linalg.norm(x.mean(axis=0)))
        return float(np.linalg.norm(x, axis=1).mean())

    return MotionParameters(
        temporal_extent_s=temporal_extent,
        log_displacement=_log(displacement, log_floor),
        log_velocity=_log(mean_norm(v), log_floor),
        log_acceleration=_log(mean_norm(a), log_floor),
        log_curvature=_log(mean_norm(va), log_floor),
    )


def segment_parameters(
    positions: np.ndarray,
    segments: Sequence[Segment],
    reading: Reading = "printed",
    log_floor: float | None = DEFAULT_LOG_FLOOR,
) -> list[MotionParameters]:
    """Parameters of each segment from (F, 6) hand positions.

    A segment covers frames [start, end); its samples are frames start..end *inclusive* (the next
    segment's first frame, when there is one), so that T equals the segment's duration and the
    segments' velocities together cover every frame interval once.
    """
    p = np.asarray(positions, dtype=float)
    result = []
    for seg in segments:
        if not 0 <= seg.start_frame < seg.end_frame <= len(p):
            raise ValueError(f"segment frames [{seg.start_frame}, {seg.end_frame}) outside 0..{len(p)}")
        stop = min(seg.end_frame + 1, len(p))
        result.append(compute_motion_parameters(p[seg.start_frame : stop], seg.frame_time, reading, log_floor))
    return result


def merge_undefined_segments(positions: np.ndarray, segments: Sequence[Segment]) -> tuple[list[Segment], int]:
    """Segments whose section-3.3 parameters are all defined in both readings, and how many merges that took.

    A segment with an undefined parameter (a zero displacement, speed, acceleration or v x a: hands that do
    not move, or too few frames) joins its shorter neighbour, and the joined segment is checked again. Raises
    ValueError when one segment is left and it is still undefined (no hand motion in the whole recording).
    """
    merged = list(segments)
    count = 0

    def undefined(seg: Segment) -> bool:
        return any(not np.all(np.isfinite(p.as_array()))
                   for reading in ("printed", "magnitude")
                   for p in segment_parameters(positions, [seg], reading, log_floor=None))

    k = 0
    while k < len(merged):
        if not undefined(merged[k]):
            k += 1
            continue
        if len(merged) == 1:
            raise ValueError("the hands do not move in the whole recording: no motion parameter is defined")
        if k == 0:
            other = 1
        elif k == len(merged) - 1:
            other = k - 1
        else:
            other = k - 1 if merged[k - 1].n_frames <= merged[k + 1].n_frames else k + 1
        first, second = sorted((k, other))
        a, b = merged[first], merged[second]
        merged[first:second + 1] = [Segment(a.start_frame, b.end_frame, a.frame_time,
                                            a.energy_integral + b.energy_integral)]
        count += 1
        k = max(first - 1, 0)  # the joined segment (and its predecessor's neighbourhood) is checked again
    return merged, count


def parameters_on_grid(
    segments: Sequence[Segment],
    parameters: Sequence[MotionParameters],
    duration_s: float | None = None,
    steps_per_second: float = 3.0,
    method: GridMethod = "centre",
) -> tuple[np.ndarray, np.ndarray]:
    """Per-segment parameters on a regular grid of ``steps_per_second`` (the report's 3 per second).

    Step k covers [k / r, (k + 1) / r) seconds, k = 0 .. floor(duration_s * r) - 1 (``duration_s``
    defaults to the end of the last segment), so only whole steps are returned.

    ``method="centre"``: a step takes the parameters of the segment containing the step's centre.
    ``method="overlap"``: a step takes the average of the parameters of all segments it overlaps,
    weighted by overlap time (of the log values, i.e. a geometric mean of the underlying quantities).
    Steps no segment covers are nan. Returns (step start times (S,), values (S, 5) in the order
    T, V, D, A, C of :meth:`MotionParameters.as_array`).
    """
    if len(segments) != len(parameters):
        raise ValueError(f"{len(segments)} segments but {len(parameters)} parameter sets")
    if not steps_per_second > 0:
        raise ValueError(f"steps_per_second must be positive, got {steps_per_second}")
    if method not in ("centre", "overlap"):
        raise ValueError(f"method must be 'centre' or 'overlap', got {method!r}")
    if duration_s is None:
        duration_s = max((s.end_s for s in segments), default=0.0)
    n_steps = math.floor(duration_s * steps_per_second + 1e-9)
    step = 1.0 / steps_per_second
    starts = np.arange(n_steps) * step
    values = np.full((n_steps, 5), np.nan)
    if not segments or n_steps == 0:
        return starts, values
    seg_start = np.array([s.start_s for s in segments])
    seg_end = np.array([s.end_s for s in segments])
    rows = np.stack([p.as_array() for p in parameters])
    if method == "centre":
        centres = starts + step / 2
        inside = (seg_start[None, :] <= centres[:, None]) & (centres[:, None] < seg_end[None, :])
        has = inside.any(axis=1)
        values[has] = rows[inside[has].argmax(axis=1)]
    else:
        overlap = np.clip(
            np.minimum(seg_end[None, :], starts[:, None] + step) - np.maximum(seg_start[None, :], starts[:, None]),
            0.0,
            None,
        )
        total = overlap.sum(axis=1)
        has = total > 0
        values[has] = (overlap[has] @ rows) / total[has, None]
    return starts, values


def motion_parameters_of(
    motion: BvhMotion,
    skeleton: SkeletonMap | ResolvedSkeleton,
    segmenter: GesturePhaseSegmenter | None = None,
    reading: Reading = "printed",
    position_smoothing_s: float = 0.0,
) -> tuple[list[Segment], list[MotionParameters]]:
    """Whole pipeline for one BVH: FK, z (section 2.2), segments, and their parameters (section 3.3).

    ``position_smoothing_s`` > 0 smooths the hand positions with a Gaussian of that standard deviation
    before the finite differences. The report does not smooth (default 0); second differences of
    captured positions are noise-sensitive (on genea2023_sample2, a 2-frame smoothing lowers the
    median magnitude-reading A by 0.8 in log units while V and D change by < 0.2).
    """
    if position_smoothing_s < 0:
        raise ValueError(f"position_smoothing_s must be >= 0, got {position_smoothing_s}")
    resolved = skeleton.resolve(motion) if isinstance(skeleton, SkeletonMap) else skeleton
    pose = forward_kinematics(motion, resolved.skeleton.scale_to_metres)
    _, omega = report_angular_velocities(motion, resolved, pose)
    z = motion_energy(omega, resolved.weights)
    segments = (segmenter or GesturePhaseSegmenter()).segment(z, motion.frame_time)
    hands = hand_positions(motion, resolved, pose)
    if position_smoothing_s > 0:
        hands = gaussian_filter1d(hands, position_smoothing_s / motion.frame_time, axis=0, mode="nearest")
    return segments, segment_parameters(hands, segments, reading)
