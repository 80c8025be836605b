"""Key poses to joint trajectories: minimum-jerk interpolation and slow random sway.

Shared by the synthetic corpus's beat gestures (``gesture_model.synthetic.gestures``) and the character's
gesture vocabulary (:mod:`gesture_motion.character_gestures`). A minimum-jerk move 10 s^3 - 15 s^4 + 6 s^5
has zero velocity and acceleration at both keys and a peak speed of :data:`MIN_JERK_PEAK` x the mean.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.ndimage import gaussian_filter1d

MIN_JERK_PEAK = 1.875


def render_keyframes(keys: Sequence[tuple[float, np.ndarray]], rest: np.ndarray, times: np.ndarray) -> np.ndarray:
    """(F, J) poses at ``times``: minimum-jerk between consecutive keys, ``rest`` before the first / after the
    last key's pose."""
    out = np.tile(rest, (times.size, 1))
    if not keys:
        return out
    key_times = np.array([t for t, _ in keys])
    poses = np.stack([p for _, p in keys])
    if np.any(np.diff(key_times) <= 0):
        bad = int(np.flatnonzero(np.diff(key_times) <= 0)[0])
        raise ValueError(f"key times must increase, got {key_times[bad]:.4f} then {key_times[bad + 1]:.4f} s")
    index = np.searchsorted(key_times, times, side="right") - 1
    inside = (index >= 0) & (index < len(keys) - 1)
    k = index[inside]
    tau = (times[inside] - key_times[k]) / (key_times[k + 1] - key_times[k])
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    out[inside] = poses[k] + s[:, None] * (poses[k + 1] - poses[k])
    out[index >= len(keys) - 1] = poses[-1]
    return out


def min_jerk_duration(start: np.ndarray, end: np.ndarray, velocity_limits: np.ndarray, share: float) -> float:
    """Shortest minimum-jerk move from ``start`` to ``end`` that keeps every joint under ``share`` x its limit."""
    return float(np.max(MIN_JERK_PEAK * np.abs(np.asarray(end) - np.asarray(start)) / (share * velocity_limits)))


def idle_track(n_frames: int, frame_time: float, amplitude_rad: float, rng: np.random.Generator,
               smoothing_s: float = 0.4) -> np.ndarray:
    """(F,) slow random sway: white noise smoothed over ``smoothing_s`` and scaled to ``amplitude_rad`` RMS."""
    noise = gaussian_filter1d(rng.standard_normal(n_frames + 64), smoothing_s / frame_time, mode="wrap")[32:-32]
    rms = float(np.sqrt(np.mean(noise**2))) or 1.0
    return amplitude_rad * noise / rms
