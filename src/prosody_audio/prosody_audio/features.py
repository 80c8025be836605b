"""Per-syllable prosody features x = (F0, dF0/dt, I) averaged over a syllable (Levine 2009, sections 4.1, 5.1).

- mean F0: mean of the F0 track (Hz) over the syllable's voiced frames;
- mean dF0/dt: mean of the finite differences (F0[k+1] - F0[k]) / time_step over pairs of adjacent frames that
  are both voiced and both inside the syllable (Hz/s); NaN with fewer than two such frames;
- mean intensity: mean of the intensity track (dB) over all frames of the syllable;
- voiced fraction: voiced frames / frames.
"""

from __future__ import annotations

import math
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


def syllable_features(f0_hz: np.ndarray, intensity_db: np.ndarray, time_step_s: float) -> SyllableFeatures:
    """Features of one syllable from its frames (F0 NaN where unvoiced)."""
    f0 = np.asarray(f0_hz, dtype=np.float64)
    intensity = np.asarray(intensity_db, dtype=np.float64)
    if f0.size == 0:
        return SyllableFeatures(math.nan, math.nan, math.nan, 0.0)
    voiced = np.isfinite(f0)
    n_voiced = int(voiced.sum())
    mean_f0 = float(f0[voiced].mean()) if n_voiced else math.nan
    slopes = df0_dt(f0, time_step_s)[1:]
    slopes = slopes[np.isfinite(slopes)]
    mean_slope = float(slopes.mean()) if slopes.size else math.nan
    return SyllableFeatures(
        mean_f0_hz=mean_f0,
        mean_df0_dt_hz_per_s=mean_slope,
        mean_intensity_db=float(intensity.mean()),
        voiced_fraction=n_voiced / f0.size,
    )
