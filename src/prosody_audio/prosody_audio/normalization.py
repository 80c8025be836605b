"""Speaker and channel normalisation of syllable features (Levine 2009, end of section 4.1).

The report notes that F0, dF0/dt and I are not invariant across speakers and channels and need per-speaker,
per-channel normalisation, with a "calibration period" online.  `SpeakerNormalizer` keeps running statistics
of the three features and turns each syllable into z-scores:

    z_F0    = (st - mean_st) / std_st          st = 12 log2(F0 / 1 Hz)   (semitones: a speaker-independent scale)
    z_dF0dt = (dF0/dt - mean) / std            in Hz/s
    z_I     = (I - mean_I) / std_I             in dB (removes the channel gain)

Statistics: Welford's running mean and variance over every syllable seen (forgetting_syllables=None), or,
with forgetting_syllables=N, exponentially weighted statistics whose weights halve every N syllables after the
calibration period (the calibration syllables form the initial estimate).  NaN features (unvoiced
syllables) do not update that feature's statistics and give a NaN z-score.  The normaliser is `calibrated`
once `calibration_syllables` syllables with a voiced F0 have been seen; before that z-scores are computed from
the statistics so far (0 for the first syllable) and flagged uncalibrated.  `reset()` forgets the speaker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from prosody_audio.stream import Syllable

MIN_STD = {"f0_st": 0.5, "df0_dt": 1.0, "intensity_db": 0.5}  # spread floors: avoid dividing by ~0


@dataclass(frozen=True)
class NormalizedProsody:
    """z-scores of one syllable's features against the running speaker statistics."""

    f0: float
    df0_dt: float
    intensity: float
    calibrated: bool


class RunningStatistic:
    """Welford mean/variance, optionally with exponential forgetting (weight decay per update)."""

    def __init__(self, decay: float | None = None) -> None:
        self.decay = decay
        self.reset()

    def reset(self) -> None:
        self.weight = 0.0
        self.mean = 0.0
        self._m2 = 0.0
        self.count = 0

    def update(self, value: float, forget: bool) -> None:
        if forget and self.decay is not None:
            self.weight *= self.decay
            self._m2 *= self.decay
        self.count += 1
        self.weight += 1.0
        delta = value - self.mean
        self.mean += delta / self.weight
        self._m2 += delta * (value - self.mean)

    @property
    def std(self) -> float:
        """Population standard deviation (0 before two values)."""
        return math.sqrt(max(self._m2, 0.0) / self.weight) if self.weight > 0 else 0.0


class SpeakerNormalizer:
    """Running per-speaker/channel z-scores of (F0, dF0/dt, I) with a calibration period."""

    def __init__(self, calibration_syllables: int = 20, forgetting_syllables: float | None = None) -> None:
        if not isinstance(calibration_syllables, int) or calibration_syllables < 1:
            raise ValueError(f"calibration_syllables: expected an integer >= 1, got {calibration_syllables!r}")
        if forgetting_syllables is not None and not (forgetting_syllables > 0 and math.isfinite(forgetting_syllables)):
            raise ValueError(f"forgetting_syllables: expected None or > 0, got {forgetting_syllables!r}")
        self.calibration_syllables = calibration_syllables
        self.forgetting_syllables = forgetting_syllables
        decay = None if forgetting_syllables is None else 0.5 ** (1.0 / forgetting_syllables)
        self.f0_st_ = RunningStatistic(decay)
        self.df0_dt_ = RunningStatistic(decay)
        self.intensity_db_ = RunningStatistic(decay)

    @property
    def calibrated(self) -> bool:
        return self.f0_st_.count >= self.calibration_syllables

    def reset(self) -> None:
        """Forget the speaker (call when the speaker or channel changes)."""
        for stat in (self.f0_st_, self.df0_dt_, self.intensity_db_):
            stat.reset()

    def update(self, syllable: Syllable) -> NormalizedProsody:
        """Add a syllable to the statistics and return its z-scores (against statistics including it)."""
        f0 = syllable.mean_f0_hz
        st = 12.0 * math.log2(f0) if math.isfinite(f0) and f0 > 0 else math.nan
        z_f0 = self._update(self.f0_st_, st, "f0_st")
        z_df0 = self._update(self.df0_dt_, syllable.mean_df0_dt_hz_per_s, "df0_dt")
        z_int = self._update(self.intensity_db_, syllable.mean_intensity_db, "intensity_db")
        return NormalizedProsody(z_f0, z_df0, z_int, self.calibrated)

    def _update(self, stat: RunningStatistic, value: float, name: str) -> float:
        if not math.isfinite(value):
            return math.nan
        stat.update(value, forget=stat.count >= self.calibration_syllables)
        return (value - stat.mean) / max(stat.std, MIN_STD[name])
