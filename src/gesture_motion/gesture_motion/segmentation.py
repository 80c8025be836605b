"""Segmentation of motion into gesture-unit phases (report section 2.2).

Levine (2009), section 2.2: with omega_j the angular velocity of joint j and u_j its perceptual weight,

    z = sum_j u_j * ||omega_j||^2                                   (section 2.2, the only equation)

"A stroke is expected to have a high z value, while a hold will have a low value ... segment boundaries
are inserted when this sum crosses an empirically determined threshold. To avoid creating small segments
due to noise, the algorithm only creates segments which exceed either a minimum length or a minimum limit
on the integral of z over the segment. To avoid unnaturally long still segments during long pauses, an
upper bound is placed on segment length."

:func:`motion_energy` computes z; :class:`GesturePhaseSegmenter` places the boundaries:

1. z is smoothed with a Gaussian of ``smoothing_s`` seconds (finite-difference noise otherwise makes
   z chatter around the threshold) and compared with ``threshold * z_reference``, where ``z_reference``
   is a robust scale of z (its ``reference_quantile``, the median by default) so that the defaults work
   for any skeleton, weights and capture; ``fit`` learns it from a whole corpus so every file is cut
   with the same absolute threshold, otherwise each file uses its own.
2. Scanning forward, each threshold crossing (up or down) closes the current segment *if* that segment
   lasts at least ``min_length_s`` or its integral of z (raw z, in units of ``z_reference`` times
   seconds) reaches ``min_integral``; otherwise the crossing is ignored and the segment goes on, which
   merges the short piece into the segment that follows it. The last piece of the recording, if too
   short, is merged into the previous segment.
3. Segments longer than ``max_length_s`` are split into the fewest parts no longer than it, each cut at
   the deepest dip of smoothed z among the positions that still allow that number of parts and leave
   every part (the remainder too) at least ``min_length_s`` long; a segment that cannot be cut so stays
   whole. No segment is shorter than :data:`MIN_SEGMENT_FRAMES`, whatever its integral.

Segments tile the recording: ``start_frame`` is inclusive, ``end_frame`` exclusive, and each segment's
``end_frame`` is the next one's ``start_frame``.

Defaults (threshold 1.0 x median of z, 0.05 s smoothing, 0.3 s minimum length, minimum integral 1.0
median-z seconds, 1.5 s maximum) were chosen with ``bench/plot_segmentation.py --sweep`` on the two
GENEA 2023 samples (and checked on the mocapbank one) so that segments fall in the 0.3-1.5 s of gesture
phases while most boundaries remain threshold crossings, not forced splits. Measured with these
defaults: genea2023_sample1 35 segments (median 0.63 s), genea2023_sample2 40 (0.68 s), mocapbank 17
(0.83 s); 94-100 % of segments within 0.3-1.5 s. A longer ``max_length_s`` (2 s) leaves 26-37 % of the
GENEA segments outside that range, a 0.1 s smoothing lengthens the median to 0.9 s.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from gesture_motion.bvh import BvhMotion
from gesture_motion.kinematics import report_angular_velocities
from gesture_motion.skeleton import ResolvedSkeleton, SkeletonMap

#: fewest frames of a segment: with the next segment's first frame that is 3 positions, 2 velocities and an
#: acceleration, so V, A and C of section 3.3 are defined; a recording's last segment, which has no next
#: frame, needs one frame more
MIN_SEGMENT_FRAMES = 2


@dataclass(frozen=True)
class Segment:
    """A gesture-phase segment: frames ``start_frame`` (inclusive) to ``end_frame`` (exclusive)."""

    start_frame: int
    end_frame: int
    frame_time: float
    #: integral of z over the segment, z units times seconds
    energy_integral: float

    @property
    def n_frames(self) -> int:
        return self.end_frame - self.start_frame

    @property
    def start_s(self) -> float:
        return self.start_frame * self.frame_time

    @property
    def end_s(self) -> float:
        """Time of the first frame after the segment (= the next segment's start)."""
        return self.end_frame * self.frame_time

    @property
    def duration_s(self) -> float:
        return self.n_frames * self.frame_time


def motion_energy(angular_velocity: np.ndarray, weights: np.ndarray | Sequence[float]) -> np.ndarray:
    """z_t = sum_j u_j ||omega_j(t)||^2 (section 2.2), in (rad/s)^2.

    ``angular_velocity``: (F, J, 3) rad/s; ``weights``: (J,) perceptual weights u_j. Returns (F,).
    """
    omega = np.asarray(angular_velocity, dtype=float)
    u = np.asarray(weights, dtype=float)
    if omega.ndim != 3 or omega.shape[2] != 3:
        raise ValueError(f"angular_velocity must be (frames, joints, 3), got shape {omega.shape}")
    if u.shape != (omega.shape[1],):
        raise ValueError(f"weights must be ({omega.shape[1]},) for {omega.shape[1]} joints, got {u.shape}")
    return np.einsum("fjk,fjk,j->f", omega, omega, u)


def motion_energy_of(motion: BvhMotion, skeleton: SkeletonMap | ResolvedSkeleton) -> np.ndarray:
    """z of section 2.2 for a BVH motion, over the report joints its skeleton map provides."""
    resolved, omega = report_angular_velocities(motion, skeleton)
    return motion_energy(omega, resolved.weights)


class GesturePhaseSegmenter:
    """Threshold-crossing segmentation of z into gesture phases (section 2.2); see the module docstring.

    Parameters
    ----------
    threshold:
        boundary level, as a multiple of the reference scale of z.
    min_length_s:
        a segment shorter than this is only created if its z integral reaches ``min_integral``.
    min_integral:
        integral of z over a segment, in units of ``z_reference`` x seconds, that makes a short segment
        worth keeping (a brief but vigorous stroke).
    max_length_s:
        longer segments are split at their deepest dips of z.
    smoothing_s:
        standard deviation of the Gaussian applied to z before thresholding (0 disables).
    reference_quantile:
        quantile of z used as its reference scale.
    z_reference:
        fixed reference scale in (rad/s)^2; overrides the fitted / per-file one.

    Attributes
    ----------
    z_reference_:
        reference scale learned by :meth:`fit`.
    """

    def __init__(
        self,
        threshold: float = 1.0,
        min_length_s: float = 0.3,
        min_integral: float = 1.0,
        max_length_s: float = 1.5,
        smoothing_s: float = 0.05,
        reference_quantile: float = 0.5,
        z_reference: float | None = None,
    ) -> None:
        self.threshold = threshold
        self.min_length_s = min_length_s
        self.min_integral = min_integral
        self.max_length_s = max_length_s
        self.smoothing_s = smoothing_s
        self.reference_quantile = reference_quantile
        self.z_reference = z_reference

    def _check_params(self) -> None:
        if not self.threshold > 0:
            raise ValueError(f"threshold must be positive, got {self.threshold}")
        if not self.min_length_s >= 0 or not self.min_integral >= 0:
            raise ValueError(f"min_length_s and min_integral must be >= 0, got {self.min_length_s}, "
                             f"{self.min_integral}")
        if not self.max_length_s > self.min_length_s:
            raise ValueError(f"max_length_s ({self.max_length_s}) must exceed min_length_s ({self.min_length_s})")
        if not self.smoothing_s >= 0:
            raise ValueError(f"smoothing_s must be >= 0, got {self.smoothing_s}")
        if not 0 < self.reference_quantile < 1:
            raise ValueError(f"reference_quantile must be in (0, 1), got {self.reference_quantile}")
        if self.z_reference is not None and not self.z_reference > 0:
            raise ValueError(f"z_reference must be positive, got {self.z_reference}")

    def fit(self, z: np.ndarray | Sequence[np.ndarray]) -> GesturePhaseSegmenter:
        """Learn ``z_reference_`` from one z series or several (a corpus), so all share one threshold."""
        self._check_params()
        series = [np.asarray(z, dtype=float)] if isinstance(z, np.ndarray) else [np.asarray(s) for s in z]
        values = np.concatenate([s.ravel() for s in series]) if series else np.zeros(0)
        self.z_reference_ = _reference(values, self.reference_quantile)
        return self

    def reference_for(self, z: np.ndarray) -> float:
        """The reference scale used for ``z``: fixed, else fitted, else this series' own quantile."""
        if self.z_reference is not None:
            return float(self.z_reference)
        fitted = getattr(self, "z_reference_", None)
        return float(fitted) if fitted is not None else _reference(z, self.reference_quantile)

    def smooth(self, z: np.ndarray, frame_time: float) -> np.ndarray:
        """z as compared with the threshold (Gaussian-smoothed over ``smoothing_s``)."""
        sigma = self.smoothing_s / frame_time
        return gaussian_filter1d(z, sigma, mode="nearest") if sigma > 0 else z.copy()

    def boundaries(self, z: np.ndarray, frame_time: float) -> np.ndarray:
        """Frame indices where segments start, plus the end (len(z)): segment k is [b[k], b[k+1])."""
        self._check_params()
        z = np.asarray(z, dtype=float)
        if z.ndim != 1:
            raise ValueError(f"z must be one value per frame (1-D), got shape {z.shape}")
        if not np.all(np.isfinite(z)) or np.any(z < 0):
            raise ValueError("z must be finite and non-negative (a weighted sum of squared speeds)")
        if not frame_time > 0:
            raise ValueError(f"frame_time must be positive, got {frame_time}")
        n = len(z)
        if n == 0:
            return np.zeros(1, dtype=int)
        reference = self.reference_for(z)
        level = self.threshold * reference
        smoothed = self.smooth(z, frame_time)
        above = smoothed >= level
        crossings = np.flatnonzero(above[1:] != above[:-1]) + 1
        # integral of raw z from frame 0 to frame k, in reference * seconds
        cumulative = np.concatenate([[0.0], np.cumsum(z) * frame_time / reference])
        min_frames = self.min_length_s / frame_time

        def worth_keeping(start: int, end: int) -> bool:
            if end - start < MIN_SEGMENT_FRAMES + (end == n):
                return False  # too few frames for an acceleration, however vigorous
            return bool(end - start >= min_frames - 1e-9 or cumulative[end] - cumulative[start] >= self.min_integral)

        starts = [0]
        for crossing in crossings:
            if worth_keeping(starts[-1], int(crossing)):
                starts.append(int(crossing))
        if len(starts) > 1 and not worth_keeping(starts[-1], n):
            starts.pop()  # a too-short tail joins the previous segment
        edges = [*starts, n]

        max_frames = max(math.floor(self.max_length_s / frame_time + 1e-9), 1)
        shortest = max(math.ceil(min_frames - 1e-9), MIN_SEGMENT_FRAMES + 1)
        split = [0]
        for start, end in itertools.pairwise(edges):
            split.extend(_split_at_dips(smoothed, start, end, max(max_frames, shortest), shortest))
        return np.array(split, dtype=int)

    def segment(self, z: np.ndarray, frame_time: float) -> list[Segment]:
        """Gesture-phase segments of a z series sampled every ``frame_time`` seconds."""
        z = np.asarray(z, dtype=float)
        edges = self.boundaries(z, frame_time)
        return [
            Segment(int(s), int(e), frame_time, float(z[s:e].sum() * frame_time))
            for s, e in itertools.pairwise(edges)
        ]


def _split_at_dips(smoothed: np.ndarray, start: int, end: int, max_frames: int, min_frames: int) -> list[int]:
    """Ends of the parts of [start, end) split into the fewest parts of at most ``max_frames``.

    Left to right, each cut goes to the deepest dip of ``smoothed`` among the positions that keep the
    part <= ``max_frames``, leave a remainder that the remaining number of parts can still cover, and make
    both the part and the remainder at least ``min_frames`` long. Where no cut can do all that (a segment
    shorter than two minimum phases), the segment stays whole, longer than ``max_frames``: a remainder below
    the minimum phase length would be an artefact (a one-frame phase has no acceleration).
    """
    ends = []
    while end - start > max_frames:
        parts = math.ceil((end - start) / max_frames)
        hi = min(start + max_frames, end - min_frames)
        lo = max(start + min_frames, end - (parts - 1) * max_frames, start + 1)
        if lo > hi:
            break
        cut = lo + int(np.argmin(smoothed[lo : hi + 1]))
        ends.append(cut)
        start = cut
    ends.append(end)
    return ends


def _reference(values: np.ndarray, quantile: float) -> float:
    if values.size == 0:
        raise ValueError("cannot derive a reference scale from an empty z series")
    reference = float(np.quantile(values, quantile))
    if reference > 0:
        return reference
    # a mostly motionless series: fall back to the mean, and to 1 for a perfectly still one
    mean = float(np.mean(values))
    return mean if mean > 0 else 1.0
