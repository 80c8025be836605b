"""Emphasis onsets from the 100 Hz intensity track, as the speech happens.

A syllable is published when it ends, 0.1-0.2 s after its intensity peak: too late for a gesture stroke
that should land on the stressed syllable (Levine 2009, section 7.5: strokes on stressed syllables). The
intensity track is known a few frames after the audio, so the rise into a loud syllable is seen before
its peak. :class:`EmphasisDetector` marks an *onset* at the first voiced frame whose intensity rises
above the speaker's running loud level: the ``quantile`` (default the loudest quarter) of the voiced
frames of the last ``window_s`` seconds, once ``min_frames`` voiced frames have been heard, and at most
one onset every ``refractory_s`` (one per loud syllable: a syllable's rise lasts 50-100 ms, syllables
follow every 0.2-0.3 s). ``min_frames`` is 15 (0.15 s of voice, about one syllable): an utterance's first
stressed syllable often comes 0.2-0.5 s into the speech, and with 50 frames the first onset of jfk.wav came
0.19 s after that syllable's peak and those of the ARCTIC and TIMIT clips were missed.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np


class EmphasisDetector:
    """Onsets of loud syllables in a stream of intensity frames (see module docstring).

    Parameters
    ----------
    quantile:
        running level (quantile of the recent voiced frames' intensity) an onset must rise above.
    window_s:
        how much voiced speech the running level remembers (seconds of frames).
    min_frames:
        voiced frames heard before the first onset (the level needs some speech to mean anything).
    refractory_s:
        least time between two onsets.
    """

    def __init__(self, quantile: float = 0.75, margin_db: float = 0.0, window_s: float = 4.0, min_frames: int = 15,
                 refractory_s: float = 0.3, frame_period_s: float = 0.01) -> None:
        if not 0.0 < quantile < 1.0:
            raise ValueError(f"quantile must be in (0, 1), got {quantile}")
        if not (window_s > 0 and frame_period_s > 0 and refractory_s >= 0 and min_frames >= 1):
            raise ValueError(f"window_s and frame_period_s must be > 0, refractory_s >= 0 and min_frames >= 1, "
                             f"got {window_s}, {frame_period_s}, {refractory_s}, {min_frames}")
        self.quantile = float(quantile)
        self.margin_db = float(margin_db)
        self.window_s = float(window_s)
        self.min_frames = int(min_frames)
        self.refractory_s = float(refractory_s)
        self.frame_period_s = float(frame_period_s)
        self.reset()

    def reset(self) -> None:
        """Forget the speaker's level (a new speaker or stream)."""
        self._recent: deque[float] = deque(maxlen=max(1, round(self.window_s / self.frame_period_s)))
        self._level = math.inf
        self._frames_since_level = 0
        self._above = False
        self._last_onset_s = -math.inf

    @property
    def level_db(self) -> float:
        """The running loud level (dB; inf until ``min_frames`` voiced frames were heard)."""
        return self._level

    def update(self, times_s: np.ndarray, intensity_db: np.ndarray, voiced: np.ndarray) -> list[float]:
        """Onset times (the frames' times) among the given frames, in time order."""
        onsets = []
        for time_s, db, is_voiced in zip(np.asarray(times_s, float), np.asarray(intensity_db, float),
                                         np.asarray(voiced, bool), strict=True):
            if not (is_voiced and math.isfinite(db)):
                self._above = False
                continue
            above = db > self._level
            if above and not self._above and time_s - self._last_onset_s >= self.refractory_s:
                onsets.append(float(time_s))
                self._last_onset_s = float(time_s)
            self._above = above
            self._recent.append(float(db))
            self._frames_since_level += 1
            # the quantile moves slowly: recomputing it every 5th frame keeps the per-frame cost small
            if len(self._recent) >= self.min_frames and (self._frames_since_level >= 5 or math.isinf(self._level)):
                recent = np.fromiter(self._recent, float, len(self._recent))
                self._level = linear_quantile(recent, self.quantile) + self.margin_db
                self._frames_since_level = 0
        return onsets


def linear_quantile(values: np.ndarray, quantile: float) -> float:
    """``np.quantile(values, quantile)`` (its default "linear" method, with numpy's interpolation formula) of a
    non-empty 1-D array without NaN, by one ``np.partition``.  numpy's own calls ``np.unique``, whose first
    call in a process imports ``numpy.ma`` (numpy 2.4: 30-170 ms), which held up the node's first syllables."""
    position = quantile * (values.size - 1)
    lower = math.floor(position)
    upper = min(lower + 1, values.size - 1)
    ordered = np.partition(values, (lower, upper))
    below, above = float(ordered[lower]), float(ordered[upper])
    weight = position - lower
    step = above - below
    return below + step * weight if weight < 0.5 else above - step * (1.0 - weight)
