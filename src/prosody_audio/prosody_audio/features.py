"""Per-syllable prosody features x = (F0, dF0/dt, I) averaged over a syllable (Levine 2009, sections 4.1, 5.1).

- mean F0: mean of the F0 track (Hz) over the syllable's voiced frames;
- mean dF0/dt: mean of the finite differences (F0[k+1] - F0[k]) / time_step over pairs of adjacent frames that
  are both voiced and both inside the syllable (Hz/s); NaN with fewer than two such frames;
- mean intensity: mean of the intensity track (dB) over all frames of the syllable;
- voiced fraction: voiced frames / frames.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def df0_dt(f0_hz: np.ndarray, time_step_s: float) -> np.ndarray:
    """Backward differences of F0 in Hz/s; NaN where this frame or the previous one is unvoiced (NaN)."""
    f0 = np.asarray(f0_hz, dtype=np.float64)
    out = np.full(f0.shape, np.nan)
    if f0.size > 1:
        out[1:] = (f0[1:] - f0[:-1]) / time_step_s  # NaN propagates across unvoiced frames
    return out


@dataclass(frozen=True)
class SyllableFeatures:
    mean_f0_hz: float
    mean_df0_dt_hz_per_s: float
    mean_intensity_db: float
    voiced_fraction: float


def syllable_features(f0_hz: Sequence[float] | np.ndarray, intensity_db: Sequence[float] | np.ndarray,
                      time_step_s: float) -> SyllableFeatures:
    """Features of one syllable from its frames (F0 NaN where unvoiced).

    Plain Python: a syllable has a few dozen frames, and this runs inside the online 10 ms hop.
    """
    f0 = [float(v) for v in f0_hz]
    levels = [float(v) for v in intensity_db]
    if not f0:
        return SyllableFeatures(math.nan, math.nan, math.nan, 0.0)
    voiced = [v for v in f0 if math.isfinite(v)]
    slopes = [(b - a) / time_step_s for a, b in itertools.pairwise(f0) if math.isfinite(a) and math.isfinite(b)]
    return SyllableFeatures(
        mean_f0_hz=sum(voiced) / len(voiced) if voiced else math.nan,
        mean_df0_dt_hz_per_s=sum(slopes) / len(slopes) if slopes else math.nan,
        mean_intensity_db=sum(levels) / len(levels),
        voiced_fraction=len(voiced) / len(f0),
    )


def span_features(f0_hz: np.ndarray, intensity_db: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                  time_step_s: float) -> list[SyllableFeatures]:
    """`syllable_features` of many frame ranges [start, end) of the same tracks at once (cumulative sums)."""
    f0 = np.asarray(f0_hz, dtype=np.float64)
    starts = np.asarray(starts, dtype=np.int64)
    ends = np.asarray(ends, dtype=np.int64)
    voiced = np.isfinite(f0)

    def csum(values: np.ndarray) -> np.ndarray:
        return np.concatenate(([0.0], np.cumsum(values)))

    n_voiced = csum(voiced)[ends] - csum(voiced)[starts]
    f0_sum = csum(np.where(voiced, f0, 0.0))
    slopes = df0_dt(f0, time_step_s)  # slope k joins frames k-1 and k: inside [start, end) for k in (start, end)
    has_slope = np.isfinite(slopes)
    slope_sum = csum(np.where(has_slope, slopes, 0.0))
    slope_n = csum(has_slope)
    level = csum(np.asarray(intensity_db, dtype=np.float64))
    first = np.minimum(starts + 1, ends)
    out = []
    for i in range(starts.size):
        a, b, length = int(starts[i]), int(ends[i]), int(ends[i] - starts[i])
        if length <= 0:
            out.append(SyllableFeatures(math.nan, math.nan, math.nan, 0.0))
            continue
        nv = float(n_voiced[i])
        ns = float(slope_n[b] - slope_n[first[i]])
        out.append(SyllableFeatures(
            mean_f0_hz=float(f0_sum[b] - f0_sum[a]) / nv if nv else math.nan,
            mean_df0_dt_hz_per_s=float(slope_sum[b] - slope_sum[first[i]]) / ns if ns else math.nan,
            mean_intensity_db=float(level[b] - level[a]) / length,
            voiced_fraction=nv / length,
        ))
    return out
