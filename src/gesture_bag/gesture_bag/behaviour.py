"""Behaviour of a gesturing character against its speech: rest in pauses, beat with the speech, vary,
use the whole body, return to rest (the bar of Levine 2009, section 7.5: characters that rest while
listening, beat on stressed syllables and vary their gestures).

ROS-free: numpy in, numbers out. The inputs are the speech as mono samples and the executed joint
motion as a :class:`MotionStream` (joint angles and velocities of the character, stamped in seconds on
the speech's own time axis: t = 0 at the first audio sample). ``bench/bench_behaviour.py`` reads both
from a demo run (its ``speech.wav`` and the bag's ``/joint_states``) and aligns them.

Definitions (every threshold is a module constant below):

Speech and pauses (:func:`segment_speech`)
    Intensity I(t) in dB per 10 ms frame, as the prosody node computes it (Praat-style Gaussian window,
    :class:`prosody_audio.intensity.GaussianIntensity`, default :class:`~prosody_audio.config.ProsodyConfig`);
    frame k covers [k, k + 1) x 10 ms. A frame is *speech* when I >= P95(I) - 25 dB (P95: the 95th
    percentile of the file's frames, the level of loud speech, so the threshold follows the recording's
    gain and sits above the noise floor of real recordings; digital silence never counts). The *speech
    span* runs from the start of the first to the end of the last speech frame; its end is the *end of
    speech*. A *pause* is a run of non-speech frames of at least 0.3 s inside the speech span; shorter
    gaps (stop closures, breaths) count as speech. *Speech time* is the speech span minus its pauses.

Arm speed
    s(t) = || dq_arm/dt ||: Euclidean norm of the executed velocities of the arm joints (shoulders,
    elbows, wrists; rad/s), from the joint states resampled at 100 Hz.

(a) pause/speech ratio (:func:`pause_speech_ratio`)
    mean s(t) over the pauses with the first 0.3 s of each skipped (the motion may finish its stroke),
    divided by mean s(t) over speech time. NaN when no pause is longer than 0.3 s. Floor: <= 0.5.

(b) coupling (:func:`envelope_speed_correlation`)
    10 Hz bins from the start of speech to the end of speech; envelope e_k = mean over the bin of
    max(I - threshold, 0) (dB above the speech threshold, 0 in silence), arm speed v_k = mean s(t) over
    the bin. r(L) = Pearson correlation of e_k with v_{k+L} for lags L = 0, 0.1, ..., 0.6 s (motion after
    the speech it answers); reported: the best r(L) and its lag. Floor: r >= 0.3 at a lag in 0-0.6 s.

(c) return to rest (:func:`settle_time`)
    The arm is *at rest* at t when s(t) < 0.1 rad/s and every arm joint is within 0.15 rad of the
    character's rest pose (max |q_j - q_rest,j|). Settle time: seconds from the end of speech to the
    first instant from which the arm stays at rest until the end of the stream, held for at least
    0.2 s; ``None`` ("never") when the stream ends first. Floor: <= 2.0 s.

(d) variety (:func:`pose_variety`, :func:`loop_share`)
    Speed minima: local minima of s(t) (smoothed over 0.1 s) in the speech span, at least 0.2 s apart,
    with a prominence of at least 0.1 rad/s (the held poses between strokes, and rest). Their arm poses
    are clustered by complete linkage on the Euclidean distance of the arm joint angles, cut at 0.5 rad
    (any two poses of a cluster differ by at most 0.5 rad). Reported: clusters per 10 s of speech span,
    and the share of the minima in the two largest clusters. Floors: >= 3 clusters / 10 s, top two < 60 %.
    Loop share: of the 1 s stretches of arm motion starting every 0.1 s that lie wholly in speech time
    (no pause: resting, and moving into and out of rest, is no loop), the fraction that *replay* an
    earlier one: the stretch moves (mean s >= 0.3 rad/s) and some such stretch that has ended by its
    start is within 0.3 rad of it. Stretches are arm poses sampled every 0.05 s; their distance is the
    mean Euclidean pose distance along the best alignment of a banded dynamic time warp (warp up to
    0.2 s; :func:`stretch_distances`), so the same gestures at a slightly different rhythm still count
    as a replay. Reported, no floor; NaN when no stretch lies in speech time.

(f) stroke timing (:func:`stroke_timing`; reported, no floor; needs the syllables)
    Stressed syllables: those whose mean intensity is in the recording's top quarter (>= the 75th percentile
    of its syllables'). Strokes: peaks of s(t) (smoothed over 0.05 s) with a prominence of at least 0.5 rad/s.
    A stressed syllable's stroke is the fastest stroke from 0.2 s before to 0.8 s after the syllable's
    intensity peak; its lag is the stroke's time minus that peak (> 0: late). Reported: how many stressed
    syllables have a stroke, the median lag, and the share of them with |lag| <= 0.2 s; beside them the same
    for times every 0.1 s over the syllables' span (:func:`chance_times`: what motion unrelated to the stress
    gives, since some stroke falls near any time while the arm gestures).

    Per stress group (:func:`grouped_stroke_timing`), the same with each stroke credited to one group: where
    stressed syllables follow closer than the window (0.1-0.5 s apart in loud phrases), a syllable's 0.8 s
    window holds the next one's stroke, and the fastest-in-window rule credits that stroke to both (one
    stroke whose size happens to beat the earlier one moves the median by 0.3-0.5 s). Stressed syllables
    within 0.3 s of the previous one (the emphasis detector's refractory time: one beat for them) form a
    group; a group's window runs from 0.2 s before its first peak to 0.8 s after its last one, ended where
    the next group's begins; its stroke is the fastest one there and its lag is measured from the nearest
    peak of the group. The control (:func:`shifted_stroke_timing`) is the same on the groups shifted by
    0.5-1.5 s either way, every 0.1 s (the stress's own spacing, moved off the speech's stress).

(e) whole body (:func:`axial_share`)
    Joint motion of joint j: integral of |dq_j/dt| dt over the speech span (rad). Share carried by the
    torso, neck and head joints: their sum over the sum over every joint of the stream. Floor: >= 10 %.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.signal import find_peaks

from gesture_motion.body_parts import ARM_PARTS, AXIAL_PARTS, joint_groups  # noqa: F401 (re-exported)
from prosody_audio.config import ProsodyConfig
from prosody_audio.intensity import SILENT_DB, GaussianIntensity

FloatArray = NDArray[np.floating[Any]]

#: intensity frame step (s), as the prosody node's tracks
FRAME_STEP_S = 0.01
#: speech frames: intensity at least P95 - this (dB)
SPEECH_BELOW_P95_DB = 25.0
#: shortest silence counted as a pause (s)
MIN_PAUSE_S = 0.3
#: start of each pause left out of (a) (s)
PAUSE_SKIP_S = 0.3
#: motion resampling step (s)
MOTION_STEP_S = 0.01
#: envelope and speed bins of (b) (s), and the largest lag (s)
ENVELOPE_BIN_S = 0.1
MAX_LAG_S = 0.6
#: rest: arm speed below (rad/s), every arm joint within (rad) of the rest pose, held at least (s)
REST_SPEED = 0.1
REST_POSE_TOLERANCE = 0.15
REST_HOLD_S = 0.2
#: speed minima of (d): smoothing (s), separation (s), prominence (rad/s)
MINIMA_SMOOTHING_S = 0.1
MINIMA_SEPARATION_S = 0.2
MINIMA_PROMINENCE = 0.1
#: pose clusters of (d): largest distance (rad) between two poses of one cluster
CLUSTER_DIAMETER = 0.5
#: loop detector of (d): stretch length (s), step between stretches (s), pose sampling in a stretch (s),
#: time warp allowed (s), distance (rad), least mean speed of a stretch (rad/s)
LOOP_WINDOW_S = 1.0
LOOP_STEP_S = 0.1
LOOP_SAMPLE_S = 0.05
LOOP_WARP_S = 0.2
LOOP_TOLERANCE = 0.3
LOOP_MIN_SPEED = 0.3

#: stroke timing of (f): stressed = intensity quantile, stroke smoothing (s) and prominence (rad/s), the
#: window around the syllable's peak (s), the lag counted as on time (s)
STRESS_QUANTILE = 0.75
STROKE_SMOOTHING_S = 0.05
STROKE_PROMINENCE = 0.5
STROKE_WINDOW_S = (-0.2, 0.8)
STROKE_ON_TIME_S = 0.2
#: stress groups of (f): stressed syllables this close (s) to the previous one share a stroke; the control's
#: shifts of the groups (s, both signs)
STRESS_GROUP_GAP_S = 0.3
CONTROL_SHIFTS_S = tuple(round(0.5 + 0.1 * k, 1) for k in range(11))



# ----- inputs -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MotionStream:
    """Executed joint motion: ``positions`` and ``velocities`` (n, joints) at ``times_s`` (audio seconds)."""

    times_s: FloatArray
    names: tuple[str, ...]
    positions: FloatArray
    velocities: FloatArray

    def __post_init__(self) -> None:
        times = np.asarray(self.times_s, dtype=float)
        positions = np.asarray(self.positions, dtype=float)
        velocities = np.asarray(self.velocities, dtype=float)
        shape = (times.size, len(self.names))
        for label, values in (("positions", positions), ("velocities", velocities)):
            if values.shape != shape:
                raise ValueError(f"MotionStream.{label}: expected shape {shape} (samples, joints), got {values.shape}")
            if not np.all(np.isfinite(values)):
                raise ValueError(f"MotionStream.{label}: not finite")
        if times.size < 2:
            raise ValueError(f"MotionStream: needs at least 2 samples, got {times.size}")
        if np.any(np.diff(times) < 0):
            raise ValueError("MotionStream.times_s: not sorted")
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "velocities", velocities)

    def columns(self, joints: Sequence[str]) -> list[int]:
        missing = [j for j in joints if j not in self.names]
        if missing:
            raise KeyError(f"joints {missing} are not in the motion stream (it has {', '.join(self.names)})")
        return [self.names.index(j) for j in joints]

    def resampled(self, step_s: float = MOTION_STEP_S) -> MotionStream:
        """The stream linearly interpolated on a uniform grid from its first sample (duplicates dropped)."""
        times, first = np.unique(self.times_s, return_index=True)
        grid = times[0] + np.arange(math.floor((times[-1] - times[0]) / step_s) + 1) * step_s

        def interp(values: FloatArray) -> FloatArray:
            return np.stack([np.interp(grid, times, values[first, j]) for j in range(values.shape[1])], axis=1)

        return MotionStream(grid, self.names, interp(self.positions), interp(self.velocities))


@dataclass(frozen=True)
class SpeechSegmentation:
    """Speech frames, the speech span and its pauses (seconds on the audio's time axis)."""

    frame_start_s: FloatArray
    intensity_db: FloatArray
    threshold_db: float
    is_speech: NDArray[np.bool_]
    start_s: float
    end_s: float
    #: (n, 2) start and end of each pause
    pauses: FloatArray

    @property
    def span_s(self) -> float:
        return self.end_s - self.start_s

    @property
    def speech_time_s(self) -> float:
        return self.span_s - float(np.sum(self.pauses[:, 1] - self.pauses[:, 0]))

    def in_span(self, times_s: FloatArray) -> NDArray[np.bool_]:
        return (times_s >= self.start_s) & (times_s < self.end_s)

    def in_pause(self, times_s: FloatArray, skip_s: float = 0.0) -> NDArray[np.bool_]:
        """True at times inside a pause, ``skip_s`` after its start at the earliest."""
        mask = np.zeros(np.shape(times_s), dtype=bool)
        for start, end in self.pauses:
            mask |= (times_s >= start + skip_s) & (times_s < end)
        return mask

    def in_speech(self, times_s: FloatArray) -> NDArray[np.bool_]:
        return self.in_span(times_s) & ~self.in_pause(times_s)


def intensity_frames(samples: FloatArray, sample_rate: int,
                     step_s: float = FRAME_STEP_S) -> tuple[FloatArray, FloatArray]:
    """(frame start s, intensity dB) of mono ``samples``; frame k covers [k, k + 1) x step_s."""
    samples = np.asarray(samples, dtype=float)
    if samples.ndim != 1 or samples.size == 0:
        raise ValueError(f"speech samples: expected a non-empty mono array, got shape {samples.shape}")
    if sample_rate <= 0:
        raise ValueError(f"speech sample rate: expected a positive rate, got {sample_rate}")
    n_frames = int(samples.size / (step_s * sample_rate))
    if n_frames < 1:
        raise ValueError(f"speech: {samples.size} samples at {sample_rate} Hz are shorter than one {step_s} s frame")
    starts = np.arange(n_frames) * step_s
    centres = np.minimum(np.round((starts + step_s / 2) * sample_rate).astype(np.int64), samples.size - 1)
    intensity = GaussianIntensity(sample_rate, ProsodyConfig())
    return starts, intensity.frames_db(samples, centres, 0, samples.size)


def segment_speech(samples: FloatArray, sample_rate: int, below_p95_db: float = SPEECH_BELOW_P95_DB,
                   min_pause_s: float = MIN_PAUSE_S) -> SpeechSegmentation:
    """Speech frames, speech span and pauses of a recording (module docstring, "Speech and pauses")."""
    starts, db = intensity_frames(samples, sample_rate)
    threshold = float(np.percentile(db, 95)) - below_p95_db
    speech = (db >= threshold) & (db > SILENT_DB)  # digital silence is never speech
    frames = np.flatnonzero(speech)
    if frames.size == 0:
        raise ValueError("speech: no frame is above the speech threshold (the recording is silent)")
    first, last = int(frames[0]), int(frames[-1])
    pauses = []
    gap_start = None
    for k in range(first, last + 1):
        if not speech[k] and gap_start is None:
            gap_start = k
        elif speech[k] and gap_start is not None:
            if (k - gap_start) * FRAME_STEP_S >= min_pause_s - 1e-9:
                pauses.append((starts[gap_start], starts[k]))
            gap_start = None
    return SpeechSegmentation(starts, db, threshold, speech, float(starts[first]), float(starts[last] + FRAME_STEP_S),
                              np.array(pauses, dtype=float).reshape(len(pauses), 2))


# ----- the metrics ----------------------------------------------------------------------------------


def arm_speed(motion: MotionStream, arm_joints: Sequence[str]) -> FloatArray:
    """|| dq_arm/dt || per sample (rad/s)."""
    return np.asarray(np.linalg.norm(motion.velocities[:, motion.columns(arm_joints)], axis=1), dtype=float)


@dataclass(frozen=True)
class PauseRatio:
    """(a): mean arm speed in pauses (first ``PAUSE_SKIP_S`` skipped) over mean arm speed in speech."""

    ratio: float
    pause_speed: float
    speech_speed: float
    n_pauses: int
    #: seconds of pause measured (after the skip) and of speech
    pause_s: float
    speech_s: float


def pause_speech_ratio(speech: SpeechSegmentation, times_s: FloatArray, speed: FloatArray,
                       skip_s: float = PAUSE_SKIP_S) -> PauseRatio:
    """(a) on a uniformly sampled arm speed."""
    step = float(np.median(np.diff(times_s)))
    in_pause = speech.in_pause(times_s, skip_s)
    in_speech = speech.in_speech(times_s)
    pause_speed = float(speed[in_pause].mean()) if in_pause.any() else math.nan
    speech_speed = float(speed[in_speech].mean()) if in_speech.any() else math.nan
    ratio = pause_speed / speech_speed if in_pause.any() and speech_speed > 0 else math.nan
    return PauseRatio(ratio, pause_speed, speech_speed, int(speech.pauses.shape[0]),
                      float(in_pause.sum() * step), float(in_speech.sum() * step))


def binned_mean(times_s: FloatArray, values: FloatArray, start_s: float, n_bins: int,
                bin_s: float = ENVELOPE_BIN_S) -> FloatArray:
    """Mean of ``values`` in bins [start + k bin, start + (k + 1) bin), k < n_bins; NaN in empty bins."""
    index = np.floor((np.asarray(times_s) - start_s) / bin_s + 1e-9).astype(np.int64)
    keep = (index >= 0) & (index < n_bins)
    sums = np.bincount(index[keep], weights=np.asarray(values)[keep], minlength=n_bins)
    counts = np.bincount(index[keep], minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


@dataclass(frozen=True)
class Coupling:
    """(b): best Pearson r between the 10 Hz envelope and arm speed over the lags, and its lag (s)."""

    best_r: float
    best_lag_s: float
    lags_s: FloatArray
    r_by_lag: FloatArray


def pearson(x: FloatArray, y: FloatArray) -> float:
    """Pearson correlation over the pairs where both are finite; NaN if either is constant or < 3 pairs."""
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return math.nan
    dx, dy = x[ok] - x[ok].mean(), y[ok] - y[ok].mean()
    norm = math.sqrt(float(np.dot(dx, dx)) * float(np.dot(dy, dy)))
    return float(np.dot(dx, dy) / norm) if norm > 0 else math.nan


def envelope_speed_correlation(speech: SpeechSegmentation, times_s: FloatArray, speed: FloatArray,
                               max_lag_s: float = MAX_LAG_S, bin_s: float = ENVELOPE_BIN_S) -> Coupling:
    """(b): envelope bins over the speech span against arm-speed bins shifted later by each lag."""
    n_bins = max(1, round(speech.span_s / bin_s))
    max_lag = round(max_lag_s / bin_s)
    above = np.maximum(speech.intensity_db - speech.threshold_db, 0.0)
    envelope = binned_mean(speech.frame_start_s, above, speech.start_s, n_bins, bin_s)
    arm = binned_mean(times_s, speed, speech.start_s, n_bins + max_lag, bin_s)
    lags = np.arange(max_lag + 1)
    r = np.array([pearson(envelope, arm[lag:lag + n_bins]) for lag in lags])
    if np.all(np.isnan(r)):
        return Coupling(math.nan, math.nan, lags * bin_s, r)
    best = int(np.nanargmax(r))
    return Coupling(float(r[best]), float(best * bin_s), lags * bin_s, r)


@dataclass(frozen=True)
class Settling:
    """(c): seconds from the end of speech until the arm stays at rest (None: not within the stream)."""

    settle_s: float | None
    #: how long the stream runs after the end of speech (s): "never" means not within this
    observed_s: float
    #: at the stream's last sample: largest arm-joint distance from the rest pose (rad), arm speed (rad/s)
    final_pose_distance: float
    final_speed: float


def settle_time(end_of_speech_s: float, motion: MotionStream, arm_joints: Sequence[str],
                rest_pose: dict[str, float]) -> Settling:
    """(c) on a uniformly sampled stream; ``rest_pose`` maps each arm joint to its rest angle (rad)."""
    missing = [j for j in arm_joints if j not in rest_pose]
    if missing:
        raise KeyError(f"rest pose has no angle for arm joints {missing}")
    cols = motion.columns(arm_joints)
    rest = np.array([rest_pose[j] for j in arm_joints])
    distance = np.max(np.abs(motion.positions[:, cols] - rest), axis=1)
    speed = np.linalg.norm(motion.velocities[:, cols], axis=1)
    after = motion.times_s >= end_of_speech_s
    times = motion.times_s[after]
    observed = float(motion.times_s[-1] - end_of_speech_s)
    final = (float(distance[-1]), float(speed[-1]))
    if times.size == 0:
        return Settling(None, observed, *final)
    at_rest = (speed[after] < REST_SPEED) & (distance[after] < REST_POSE_TOLERANCE)
    moving = np.flatnonzero(~at_rest)
    first_rest = 0 if moving.size == 0 else int(moving[-1]) + 1
    if first_rest >= times.size or times[-1] - times[first_rest] < REST_HOLD_S - 1e-9:
        return Settling(None, observed, *final)
    return Settling(float(max(0.0, times[first_rest] - end_of_speech_s)), observed, *final)


@dataclass(frozen=True)
class Variety:
    """(d): pose clusters at speed minima and the loop share."""

    n_minima: int
    n_clusters: int
    clusters_per_10s: float
    top_two_share: float
    loop_share: float
    #: cluster label (1..n_clusters) of each minimum, and the minima's times (s)
    labels: NDArray[np.int64] = field(repr=False)
    minima_s: FloatArray = field(repr=False)


def speed_minima(times_s: FloatArray, speed: FloatArray) -> NDArray[np.int64]:
    """Indices of the arm speed's minima (module docstring, (d)) on a uniform grid."""
    step = float(np.median(np.diff(times_s)))
    width = max(1, round(MINIMA_SMOOTHING_S / step))
    smooth = np.convolve(speed, np.ones(width) / width, mode="same")
    # a flat stretch (rest) counts once, at its middle: find_peaks reports plateaus' midpoints
    minima, _ = find_peaks(-smooth, distance=max(1, round(MINIMA_SEPARATION_S / step)),
                           prominence=MINIMA_PROMINENCE)
    return np.asarray(minima, dtype=np.int64)


def cluster_poses(poses: FloatArray, diameter: float = CLUSTER_DIAMETER) -> NDArray[np.int64]:
    """Complete-linkage cluster labels (1..k) of pose rows: two poses of a cluster differ by <= diameter."""
    if poses.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    if poses.shape[0] == 1:
        return np.ones(1, dtype=np.int64)
    return np.asarray(fcluster(linkage(poses, method="complete"), t=diameter, criterion="distance"), dtype=np.int64)


def stretch_distances(stretch: FloatArray, others: FloatArray, band: int) -> FloatArray:
    """Banded symmetric DTW of one pose stretch (n, joints) against each of ``others`` (m, n, joints).

    Sakoe-Chiba: steps (1, 1) weigh 2 d, (1, 0) and (0, 1) weigh d, |i - j| <= band, total divided by
    2 n: the mean Euclidean pose distance (rad) along the best alignment (0 for the same stretch).
    """
    n = stretch.shape[0]
    local = np.linalg.norm(others[:, :, None, :] - stretch[None, None, :, :], axis=3)  # (m, n_other, n_this)
    cost = np.full((others.shape[0], n + 1, n + 1), np.inf)
    cost[:, 0, 0] = 0.0
    for a in range(1, n + 1):
        for b in range(max(1, a - band), min(n, a + band) + 1):
            d = local[:, a - 1, b - 1]
            cost[:, a, b] = np.minimum(np.minimum(cost[:, a - 1, b - 1] + 2 * d, cost[:, a - 1, b] + d),
                                       cost[:, a, b - 1] + d)
    return cost[:, n, n] / (2 * n)


def loop_share(speech: SpeechSegmentation, motion: MotionStream, arm_joints: Sequence[str]) -> float:
    """Fraction of the stretches in speech time whose arm motion replays an earlier one (docstring, (d))."""
    cols = motion.columns(arm_joints)
    n_steps = round(speech.span_s / LOOP_STEP_S)
    if n_steps == 0:
        return math.nan
    grid = speech.start_s + np.arange(n_steps) * LOOP_STEP_S
    samples = round(LOOP_WINDOW_S / LOOP_SAMPLE_S)
    band = round(LOOP_WARP_S / LOOP_SAMPLE_S)
    offsets = np.arange(samples) * LOOP_SAMPLE_S
    times = (grid[:, None] + offsets[None, :]).ravel()
    # only stretches wholly in speech time (no pause, not past the end) and in the stream: resting in
    # pauses, and the moves into and out of rest, are not loops
    in_speech = speech.in_speech(times).reshape(n_steps, samples).all(axis=1) & (grid + LOOP_WINDOW_S <= speech.end_s)
    valid = in_speech & (grid >= motion.times_s[0] - 1e-9) & (grid + LOOP_WINDOW_S <= motion.times_s[-1] + 1e-9)
    if not valid.any():
        return math.nan
    stretches = np.stack([np.interp(times, motion.times_s, motion.positions[:, c]) for c in cols], axis=1)
    stretches = stretches.reshape(n_steps, samples, len(cols))
    speed = np.linalg.norm(motion.velocities[:, cols], axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(speed)])
    first = np.searchsorted(motion.times_s, grid)
    last = np.searchsorted(motion.times_s, grid + LOOP_WINDOW_S)
    mean_speed = (cumulative[last] - cumulative[first]) / np.maximum(last - first, 1)
    lag = round(LOOP_WINDOW_S / LOOP_STEP_S)  # a stretch starting that many steps earlier has ended
    replays = 0
    for i in range(lag, n_steps):
        candidates = np.flatnonzero(valid[:i - lag + 1])
        if not valid[i] or mean_speed[i] < LOOP_MIN_SPEED or candidates.size == 0:
            continue
        replays += bool(stretch_distances(stretches[i], stretches[candidates], band).min() < LOOP_TOLERANCE)
    return replays / int(valid.sum())


def pose_variety(speech: SpeechSegmentation, motion: MotionStream, arm_joints: Sequence[str]) -> Variety:
    """(d) on a uniformly sampled stream."""
    speed = arm_speed(motion, arm_joints)
    minima = speed_minima(motion.times_s, speed)
    minima = minima[speech.in_span(motion.times_s[minima])]
    labels = cluster_poses(motion.positions[minima][:, motion.columns(arm_joints)])
    n_clusters = int(labels.max()) if labels.size else 0
    sizes = np.sort(np.bincount(labels)[1:])[::-1] if labels.size else np.zeros(0)
    top_two = float(sizes[:2].sum() / labels.size) if labels.size else math.nan
    per_10s = n_clusters / speech.span_s * 10.0 if speech.span_s > 0 else math.nan
    return Variety(int(minima.size), n_clusters, per_10s, top_two, loop_share(speech, motion, arm_joints),
                   labels, motion.times_s[minima])


@dataclass(frozen=True)
class WholeBody:
    """(e): share of joint motion (integral of |dq/dt| dt) carried by the torso, neck and head joints."""

    axial_share: float
    axial_rad: float
    total_rad: float


def axial_share(speech: SpeechSegmentation, motion: MotionStream, axial_joints: Sequence[str]) -> WholeBody:
    """(e) over the speech span, on a uniformly sampled stream; the total is over every joint of the stream."""
    step = float(np.median(np.diff(motion.times_s)))
    span = speech.in_span(motion.times_s)
    path = np.abs(motion.velocities[span]).sum(axis=0) * step
    axial = float(path[motion.columns(axial_joints)].sum())
    total = float(path.sum())
    return WholeBody(axial / total if total > 0 else math.nan, axial, total)


# ----- everything, and the floors --------------------------------------------------------


@dataclass(frozen=True)
class StrokeTiming:
    """(f): per stressed syllable (intensity peak, s) the lag of its stroke (s, NaN: no stroke in the window)."""

    stressed_peaks_s: FloatArray
    lags_s: FloatArray

    @property
    def n_stressed(self) -> int:
        return int(self.stressed_peaks_s.size)

    @property
    def n_with_stroke(self) -> int:
        return int(np.count_nonzero(np.isfinite(self.lags_s)))

    @property
    def median_lag_s(self) -> float:
        found = self.lags_s[np.isfinite(self.lags_s)]
        return float(np.median(found)) if found.size else math.nan

    @property
    def on_time_share(self) -> float:
        """Share of the stressed syllables with a stroke within STROKE_ON_TIME_S of their peak."""
        if not self.n_stressed:
            return math.nan
        found = self.lags_s[np.isfinite(self.lags_s)]
        return float(np.count_nonzero(np.abs(found) <= STROKE_ON_TIME_S)) / self.n_stressed


def stressed_syllables(peaks_s: FloatArray, intensity_db: FloatArray,
                       quantile: float = STRESS_QUANTILE) -> FloatArray:
    """Intensity peaks (s) of the syllables at or above the recording's ``quantile`` of syllable intensity."""
    peaks, intensity = np.asarray(peaks_s, dtype=float), np.asarray(intensity_db, dtype=float)
    if peaks.shape != intensity.shape:
        raise ValueError(f"syllable peaks {peaks.shape} and intensities {intensity.shape} differ in shape")
    if peaks.size == 0:
        return peaks
    return np.sort(peaks[intensity >= np.quantile(intensity, quantile)])


def stroke_timing(stressed_peaks_s: FloatArray, times_s: FloatArray, speed: FloatArray) -> StrokeTiming:
    """(f) of the module docstring, on arm speed ``speed`` sampled uniformly at ``times_s``."""
    peaks = np.asarray(stressed_peaks_s, dtype=float)
    strokes, heights = _stroke_peaks(times_s, speed)
    lags = np.full(peaks.size, math.nan)
    for k, peak in enumerate(peaks):
        inside = np.flatnonzero((strokes >= peak + STROKE_WINDOW_S[0]) & (strokes <= peak + STROKE_WINDOW_S[1]))
        if inside.size:
            lags[k] = float(strokes[inside[np.argmax(heights[inside])]] - peak)
    return StrokeTiming(peaks, lags)


def _stroke_peaks(times_s: FloatArray, speed: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Times and heights of the strokes of (f): peaks of ``speed`` smoothed over STROKE_SMOOTHING_S."""
    step = float(np.median(np.diff(times_s)))
    width = max(1, round(STROKE_SMOOTHING_S / step))
    smooth = np.convolve(speed, np.ones(width) / width, mode="same")
    found = find_peaks(smooth, prominence=STROKE_PROMINENCE)[0]
    return np.asarray(times_s)[found], smooth[found]


def stress_groups(stressed_peaks_s: FloatArray, gap_s: float = STRESS_GROUP_GAP_S) -> list[FloatArray]:
    """The stressed peaks (s) in groups: a peak within ``gap_s`` of the previous one joins its group."""
    peaks = np.sort(np.asarray(stressed_peaks_s, dtype=float))
    if peaks.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(peaks) > gap_s) + 1
    return [np.asarray(g) for g in np.split(peaks, cuts)]


def _group_lags(groups: list[FloatArray], strokes: FloatArray, heights: FloatArray, shift_s: float) -> FloatArray:
    lags = np.full(len(groups), math.nan)
    for k, group in enumerate(groups):
        members = group + shift_s
        start = members[0] + STROKE_WINDOW_S[0]
        end = members[-1] + STROKE_WINDOW_S[1]
        if k + 1 < len(groups):
            end = min(end, groups[k + 1][0] + shift_s + STROKE_WINDOW_S[0])
        inside = np.flatnonzero((strokes >= start) & (strokes < end))
        if inside.size:
            stroke = strokes[inside[np.argmax(heights[inside])]]
            lags[k] = float(stroke - members[np.argmin(np.abs(members - stroke))])
    return lags


def grouped_stroke_timing(stressed_peaks_s: FloatArray, times_s: FloatArray, speed: FloatArray,
                          gap_s: float = STRESS_GROUP_GAP_S) -> StrokeTiming:
    """(f) per stress group (module docstring): one entry per group (its first peak, its stroke's lag)."""
    groups = stress_groups(stressed_peaks_s, gap_s)
    strokes, heights = _stroke_peaks(times_s, speed)
    return StrokeTiming(np.array([g[0] for g in groups]), _group_lags(groups, strokes, heights, 0.0))


def shifted_stroke_timing(stressed_peaks_s: FloatArray, times_s: FloatArray, speed: FloatArray,
                          shifts_s: Sequence[float] = CONTROL_SHIFTS_S,
                          gap_s: float = STRESS_GROUP_GAP_S) -> StrokeTiming:
    """The control of :func:`grouped_stroke_timing`: the groups shifted by each of ``shifts_s`` and its
    negative, pooled (one entry per group and shift; groups shifted outside the motion have no stroke)."""
    groups = stress_groups(stressed_peaks_s, gap_s)
    strokes, heights = _stroke_peaks(times_s, speed)
    signed = [sign * float(d) for d in shifts_s for sign in (-1.0, 1.0)]
    firsts = [g[0] + d for d in signed for g in groups]
    lags = [_group_lags(groups, strokes, heights, d) for d in signed]
    return StrokeTiming(np.array(firsts), np.concatenate(lags) if lags else np.zeros(0))


def chance_times(peaks_s: FloatArray, step_s: float = 0.1) -> FloatArray:
    """The control of (f): times every ``step_s`` from the first to the last syllable peak."""
    peaks = np.asarray(peaks_s, dtype=float)
    if peaks.size == 0:
        return peaks
    return np.arange(float(peaks.min()), float(peaks.max()) + 1e-9, step_s)


@dataclass(frozen=True)
class Floors:
    """The bar each metric must meet."""

    max_pause_ratio: float = 0.5
    min_correlation: float = 0.3
    max_settle_s: float = 2.0
    min_clusters_per_10s: float = 3.0
    max_top_two_share: float = 0.6
    min_axial_share: float = 0.10


@dataclass(frozen=True)
class BehaviourReport:
    speech: SpeechSegmentation = field(repr=False)
    pause: PauseRatio
    coupling: Coupling
    settling: Settling
    variety: Variety
    whole_body: WholeBody

    def checks(self, floors: Floors | None = None) -> dict[str, bool | None]:
        """Per metric: meets its floor (True), misses it (False), or cannot be measured here (None)."""
        f = floors or Floors()
        ratio, r = self.pause.ratio, self.coupling.best_r
        return {
            "a_pause_ratio": None if math.isnan(ratio) else ratio <= f.max_pause_ratio,
            "b_correlation": None if math.isnan(r) else r >= f.min_correlation,
            "c_settle": self.settling.settle_s is not None and self.settling.settle_s <= f.max_settle_s,
            "d_clusters": self.variety.clusters_per_10s >= f.min_clusters_per_10s,
            "d_top_two": (None if math.isnan(self.variety.top_two_share)
                          else self.variety.top_two_share < f.max_top_two_share),
            "e_axial_share": (None if math.isnan(self.whole_body.axial_share)
                              else self.whole_body.axial_share >= f.min_axial_share),
        }


def evaluate_behaviour(samples: FloatArray, sample_rate: int, motion: MotionStream, rest_pose: dict[str, float],
                       arm_joints: Sequence[str] | None = None,
                       axial_joints: Sequence[str] | None = None) -> BehaviourReport:
    """Every metric of the module docstring for one recording and the motion that went with it.

    ``motion`` is on the audio's time axis; it is resampled at MOTION_STEP_S first. Joint groups default
    to :func:`joint_groups` of the stream's names; ValueError when the stream has no arm joints.
    """
    default_arm, default_axial = joint_groups(motion.names)
    arm = list(arm_joints) if arm_joints is not None else default_arm
    axial = list(axial_joints) if axial_joints is not None else default_axial
    if not arm:
        raise ValueError(f"motion stream has no arm joints (names with {ARM_PARTS}): {', '.join(motion.names)}")
    speech = segment_speech(samples, sample_rate)
    uniform = motion.resampled(MOTION_STEP_S)
    speed = arm_speed(uniform, arm)
    return BehaviourReport(
        speech=speech,
        pause=pause_speech_ratio(speech, uniform.times_s, speed),
        coupling=envelope_speed_correlation(speech, uniform.times_s, speed),
        settling=settle_time(speech.end_s, uniform, arm, rest_pose),
        variety=pose_variety(speech, uniform, arm),
        whole_body=axial_share(speech, uniform, axial),
    )
