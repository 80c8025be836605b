"""Syllable segmentation from the intensity curve (Levine 2009, section 4.2, after Maeran et al.).

Frames are *active* when voiced and louder than (maximum intensity - silence_threshold_db); boundaries are
inserted at every change of activity (voiced/unvoiced transitions and silence).  Inside an active stretch:

Offline (`segment_offline`, first paragraph of 4.2): the peaks of the curve are its local maxima; a syllable
peak is a peak that is the highest within +/- peak_window_s (inside the stretch); a boundary goes at the
lowest trough between two consecutive syllable peaks.  Two peaks whose trough is less than
min_peak_prominence_db below the lower of them are one syllable (the lower peak is dropped), so ripples of
the intensity curve do not split syllables.

Online (`ProgressiveSegmenter`, second paragraph of 4.2): the curve is scanned frame by frame.  The current
peak is the highest maximum within peak_window_s; scanning continues to the next local maximum; if it is at
least peak_window_s after the current peak (and the trough between them is prominent), the current peak's
syllable ends at the lowest point between the two.  The decision needs one frame after that local maximum,
or is taken earlier, as soon as the curve has risen min_peak_prominence_db above the trough at least
peak_window_s after the peak (the coming maximum then necessarily satisfies both conditions).  After a deep
trough (at least deep_trough_db below the peak) a rise of deep_trough_rise_db suffices for this early
decision: a heuristic (the coming maximum is then prominent in nearly every case, measured in
bench/prosody_accuracy.py as online-vs-offline boundary agreement) that saves a frame of look-ahead.
`end_before` closes a syllable at a voiced-to-unvoiced transition as soon as the voicing of the next frame
is known, before its intensity is.

The maximum intensity is the global maximum offline and the running maximum online (falling by
running_peak_decay_db_per_s, so that a single loud event does not silence a long live stream).  Stretches shorter than
min_syllable_s are dropped (they are unvoiced blips, not syllables).  Syllables are half-open frame ranges
[start, end); a trough frame starts the following syllable, and the boundary time is the trough frame's
time (transitions of activity lie half a frame before the first frame that changed).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from prosody_audio.config import ProsodyConfig


@dataclass(frozen=True)
class SyllableSpan:
    """Frame indices of one syllable: frames [start, end), peak frame.

    A boundary at an intensity trough lies on the trough frame itself (start_at_trough / end_at_trough);
    a boundary at a voiced/unvoiced or silence transition lies between two frames.
    """

    start: int
    end: int
    peak: int
    start_at_trough: bool = False
    end_at_trough: bool = False


def active_frames(intensity_db: np.ndarray, voiced: np.ndarray, reference_db: float, config: ProsodyConfig
                  ) -> np.ndarray:
    """Voiced frames louder than reference_db - silence_threshold_db."""
    return np.asarray(voiced, dtype=bool) & (np.asarray(intensity_db) > reference_db - config.silence_threshold_db)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.diff(padded)
    starts = np.nonzero(edges == 1)[0]
    ends = np.nonzero(edges == -1)[0]
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _window_frames(config: ProsodyConfig) -> int:
    return max(1, round(config.peak_window_s / config.time_step_s))


def _min_frames(config: ProsodyConfig) -> int:
    return max(1, round(config.min_syllable_s / config.time_step_s))


def segment_offline(intensity_db: np.ndarray, voiced: np.ndarray, config: ProsodyConfig) -> list[SyllableSpan]:
    """Offline segmentation of whole tracks (section 4.2, first paragraph)."""
    intensity = np.asarray(intensity_db, dtype=np.float64)
    if intensity.size == 0:
        return []
    active = active_frames(intensity, voiced, float(intensity.max()), config)
    radius = _window_frames(config)
    spans: list[SyllableSpan] = []
    for start, end in _runs(active):
        if end - start < _min_frames(config):
            continue
        seg = intensity[start:end]
        # peaks of the curve: local maxima (the stretch's first frame counts, as online)
        is_max = np.zeros(seg.size, dtype=bool)
        is_max[1:-1] = (seg[1:-1] >= seg[:-2]) & (seg[1:-1] > seg[2:])  # a plateau counts at its end
        is_max[0] = True
        maxima = np.nonzero(is_max)[0]
        # keep a peak if no higher peak lies within +/- radius (ties: the earlier one)
        peaks = [int(m) for m in maxima
                 if not np.any((np.abs(maxima - m) <= radius) & ((seg[maxima] > seg[m]) |
                                                                  ((seg[maxima] == seg[m]) & (maxima < m))))]
        peaks = _merge_shallow(seg, peaks, config.min_peak_prominence_db)
        bounds = [start]
        for a, b in itertools.pairwise(peaks):
            bounds.append(start + a + int(np.argmin(seg[a:b + 1])))
        bounds.append(end)
        last = len(peaks) - 1
        for i, p in enumerate(peaks):
            spans.append(SyllableSpan(bounds[i], bounds[i + 1], start + p, i > 0, i < last))
    return spans


def _merge_shallow(seg: np.ndarray, peaks: list[int], prominence_db: float) -> list[int]:
    """Drop the lower of two neighbouring peaks while their trough is shallower than prominence_db."""
    peaks = list(peaks)
    while len(peaks) > 1:
        depths = [
            min(seg[a], seg[b]) - float(np.min(seg[a:b + 1])) for a, b in itertools.pairwise(peaks)
        ]
        i = int(np.argmin(depths))
        if depths[i] >= prominence_db:
            break
        a, b = peaks[i], peaks[i + 1]
        peaks.pop(i + 1 if seg[b] < seg[a] else i)
    return peaks


class ProgressiveSegmenter:
    """Online segmentation (section 4.2, second paragraph): feed frames one by one, get finished syllables.

    `emit(span)` is called for each syllable as soon as its end is known.
    """

    def __init__(self, config: ProsodyConfig, emit: Callable[[SyllableSpan], None]) -> None:
        self.config = config
        self.emit = emit
        self.radius = _window_frames(config)
        self.min_frames = _min_frames(config)
        self._reference_decay_db = config.running_peak_decay_db_per_s * config.time_step_s
        self.reset()

    def reset(self) -> None:
        self.reference_db = -np.inf  # running maximum intensity (slowly decaying)
        self._in_run = False
        self._index = -1
        self._start = 0
        self._peak = 0
        self._peak_db = -np.inf
        self._trough = -1
        self._trough_db = np.inf
        self._prev_db = -np.inf  # intensity of frame index-1 and index-2 (local maximum test)
        self._prev2_db = -np.inf
        self._run_start = 0
        self._start_at_trough = False

    @property
    def open_start(self) -> int | None:
        """First frame of the syllable being built, or None outside active stretches."""
        return self._start if self._in_run else None

    def push_frame(self, intensity_db: float, voiced: bool) -> None:
        """Add the next frame (frames are indexed from 0 in push order)."""
        self._index += 1
        k = self._index
        self.reference_db = max(intensity_db, self.reference_db - self._reference_decay_db)
        active = bool(voiced) and intensity_db > self.reference_db - self.config.silence_threshold_db
        if not active:
            if self._in_run:
                self._close_run(k)
            self._prev2_db, self._prev_db = -np.inf, -np.inf
            return
        if not self._in_run:
            self._in_run = True
            self._run_start = self._start = k
            self._start_at_trough = False
            self._peak, self._peak_db = k, intensity_db
            self._trough, self._trough_db = -1, np.inf
            self._prev2_db, self._prev_db = -np.inf, intensity_db
            return
        # frame k-1 is a local maximum if it rose from k-2 and frame k is lower
        m = k - 1
        if self._prev2_db <= self._prev_db > intensity_db and m > self._peak:
            self._on_local_max(m, self._prev_db)
        if k > self._peak and intensity_db < self._trough_db:
            self._trough, self._trough_db = k, intensity_db
        elif self._trough >= 0 and k - self._peak >= self.radius and self._rises_past_trough(intensity_db):
            # early decision: the curve has already risen a full prominence above the trough, so the next
            # local maximum (>= this level, > radius after the peak) will close the syllable at this trough
            self.emit(SyllableSpan(self._start, self._trough, self._peak, self._start_at_trough, True))
            self._start_at_trough = True
            self._start = self._trough
            self._peak, self._peak_db = k, intensity_db
            self._trough, self._trough_db = -1, np.inf
        self._prev2_db, self._prev_db = self._prev_db, intensity_db

    def _rises_past_trough(self, intensity_db: float) -> bool:
        prominence = self.config.min_peak_prominence_db
        depth = self._peak_db - self._trough_db
        rise = intensity_db - self._trough_db
        if depth >= max(prominence, self.config.deep_trough_db):
            return rise >= self.config.deep_trough_rise_db
        return min(depth, rise) >= prominence

    def _on_local_max(self, m: int, m_db: float) -> None:
        far = m - self._peak >= self.radius
        deep = self._trough >= 0 and min(self._peak_db, m_db) - self._trough_db >= self.config.min_peak_prominence_db
        if far and deep:
            self.emit(SyllableSpan(self._start, self._trough, self._peak, self._start_at_trough, True))
            self._start_at_trough = True
            self._start = self._trough
            self._peak, self._peak_db = m, m_db
            self._trough, self._trough_db = -1, np.inf
        elif m_db > self._peak_db:
            # higher maximum within the window (or across a shallow trough): it is the peak
            self._peak, self._peak_db = m, m_db
            self._trough, self._trough_db = -1, np.inf

    def end_before(self, frame: int) -> None:
        """The next frame is known to be inactive (unvoiced) before its intensity is: close the open stretch
        at it now.  Pushing that frame later then only updates the running reference, so the syllables are
        the same as without this call, only emitted a little earlier."""
        if self._in_run and frame == self._index + 1:
            self._close_run(frame)
            self._prev2_db, self._prev_db = -np.inf, -np.inf

    def _close_run(self, end: int) -> None:
        self._in_run = False
        if end - self._run_start >= self.min_frames and end > self._start:
            self.emit(SyllableSpan(self._start, end, self._peak, self._start_at_trough, False))

    def finish(self) -> None:
        """End of stream: close the open stretch."""
        if self._in_run:
            self._close_run(self._index + 1)
