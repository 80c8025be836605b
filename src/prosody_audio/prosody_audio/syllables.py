"""Syllable segmentation from the intensity curve (Levine 2009, section 4.2, after Maeran et al.).

One progressive algorithm (`ProgressiveSegmenter`, the second paragraph of 4.2) decides every syllable,
offline and online: `segment_offline` runs it over whole tracks, the stream (stream.py) feeds it frame by
frame as their intensity and voicing become known.  Both therefore give the same syllables from the same
frames (online, a frame's voicing may still come from the best current pitch path, see stream.py), and
online only waits for what a decision needs.

Frames are *active* when voiced and louder than (reference - silence_threshold_db), the reference being the
running maximum intensity (falling by running_peak_decay_db_per_s, so that a single loud event does not
silence a long live stream); boundaries go at every change of activity (voiced/unvoiced transitions and
silence).  Inside an active stretch the nucleus curve (the stream's pre-emphasised intensity, see
ProsodyConfig.nucleus_preemphasis) is scanned frame by frame: the current peak is the highest
frame of the syllable so far, the trough the lowest frame after that peak.  The syllable ends at the trough
(which starts the next one) as soon as
  * the syllable it closes is at least min_syllable_s long, and either
  * the trough lies at least deep_trough_db below the peak and the curve has risen again by
    deep_trough_rise_db (the next peak is then nearly always prominent), or
  * it is a shallower dip, at least min_peak_prominence_db below the peak, at least peak_window_s after
    the peak, closing a syllable at least shallow_trough_min_syllable_s long, and the curve has risen by
    shallow_trough_rise_db above it.  Words split at such dips (vowel-glide-vowel, diphthongs, a dip of
    the voice inside a long vowel) are the commonest error of intensity-based nuclei; the length
    condition tells them apart from the consonant dips between short syllables, and needs no look-ahead.
The frame proving the rise must be loud (above the silence threshold) but need not be voiced.  A loud
inactive (unvoiced) frame ends the voiced stretch: after a trough that satisfies the length and depth
conditions above, the syllable ends at the trough if the frame proves the rise (a fricative or burst,
loud in the pre-emphasised curve), and also, whatever its rise, if it is not below the trough and the
piece from the trough to it is a fragment (shorter than min_syllable_s, dropped): no further peak can
follow in this stretch, so the rise needs no margin against ripple there.  So the syllable ending at a
trough is proven by levels alone: online, once the frames just after the trough are above it (levels
final) and one of them proves the rise (lower bounds of its levels suffice), the syllable ends at the
trough whichever of them turn out voiced, and the stream needs not wait for the pitch path to settle
their voicing (`close_early`).
A frame at least as high as the peak before any trough qualified replaces the peak (a shallow dip between
two maxima does not split them).  Stretches, and last pieces of a stretch after a trough, shorter than
min_syllable_s are dropped (unvoiced blips and fragments, not syllables).  Syllables are half-open frame
ranges [start, end); a trough frame starts the following syllable, and the boundary time is the trough
frame's time (transitions of activity lie half a frame before the first frame that changed).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from prosody_audio.compiled import kernels as _kernels
from prosody_audio.config import ProsodyConfig

EARLY_MARGIN_DB = 0.01  # see ProgressiveSegmenter.close_early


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


def _window_frames(config: ProsodyConfig) -> int:
    return max(1, round(config.peak_window_s / config.time_step_s))


def _min_frames(config: ProsodyConfig) -> int:
    return max(1, round(config.min_syllable_s / config.time_step_s))


def _shallow_min_frames(config: ProsodyConfig) -> int:
    return max(1, round(config.shallow_trough_min_syllable_s / config.time_step_s))


def segment_offline(intensity_db: np.ndarray, voiced: np.ndarray, config: ProsodyConfig,
                    nucleus_db: np.ndarray | None = None) -> list[SyllableSpan]:
    """Segmentation of whole tracks: the progressive segmenter run over every frame (nucleus_db: the curve
    scanned for peaks and troughs, default the intensity)."""
    if _kernels is not None:  # the same frame loop in C (test_kernels.py compares the two)
        levels_c = np.ascontiguousarray(intensity_db, dtype=np.float64)
        curve_c = levels_c if nucleus_db is None else np.ascontiguousarray(nucleus_db, dtype=np.float64)
        return [SyllableSpan(*span) for span in _kernels.segment_frames(
            levels_c, np.ascontiguousarray(voiced, dtype=np.bool_), curve_c, config.silence_threshold_db,
            config.running_peak_decay_db_per_s * config.time_step_s, _min_frames(config),
            _shallow_min_frames(config), _window_frames(config),
            config.min_peak_prominence_db, config.deep_trough_db, config.deep_trough_rise_db,
            config.shallow_trough_rise_db)]
    spans: list[SyllableSpan] = []
    segmenter = ProgressiveSegmenter(config, spans.append)
    levels = np.asarray(intensity_db, dtype=np.float64).tolist()
    curve = levels if nucleus_db is None else np.asarray(nucleus_db, dtype=np.float64).tolist()
    for level, is_voiced, nucleus in zip(levels, np.asarray(voiced, dtype=bool).tolist(), curve, strict=True):
        segmenter.push_frame(level, is_voiced, nucleus)
    segmenter.finish()
    return spans


class ProgressiveSegmenter:
    """Feed frames one by one, get finished syllables: `emit(span)` is called for each syllable as soon as
    its end is known (see the module docstring for the rule)."""

    def __init__(self, config: ProsodyConfig, emit: Callable[[SyllableSpan], None]) -> None:
        self.config = config
        self.emit = emit
        self.radius = _window_frames(config)
        self.min_frames = _min_frames(config)
        self.shallow_min_frames = _shallow_min_frames(config)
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
        self._start_at_trough = False
        self._closed_early = -1  # frame whose lower bounds already closed the syllable at the trough
        self._emitted_trough = -1  # trough whose closing syllable close_early emitted already

    @property
    def awaits_rise(self) -> bool:
        """A trough is pending and its syllable not yet emitted: the next frames may close it (`close_early`)."""
        return self._in_run and self._trough >= 0 and self._emitted_trough != self._trough

    @property
    def open_start(self) -> int | None:
        """First frame of the syllable being built, or None outside active stretches."""
        return self._start if self._in_run else None

    def push_frame(self, intensity_db: float, voiced: bool, nucleus_db: float | None = None) -> None:
        """Add the next frame (frames are indexed from 0 in push order): its intensity decides silence,
        its nucleus curve (default: the intensity) peaks and troughs."""
        self._index += 1
        k = self._index
        self.reference_db = max(intensity_db, self.reference_db - self._reference_decay_db)
        loud = intensity_db > self.reference_db - self.config.silence_threshold_db
        if nucleus_db is not None:
            intensity_db = nucleus_db
        if not (voiced and loud):
            if self._in_run:
                if self._closed_early == k or (loud and self._trough >= 0 and self._inactive_closes(k, intensity_db)):
                    # a loud frame ending the stretch not below a qualifying trough: the syllable ends at the
                    # trough, and the piece from it to this frame is a fragment (see _close_run)
                    self._split_at_trough(k)
                self._close_run(k)
            return
        if not self._in_run:
            self._in_run = True
            self._start = k
            self._start_at_trough = False
            self._peak, self._peak_db = k, intensity_db
            self._trough, self._trough_db = -1, np.inf
            return
        if self._trough >= 0 and (self._closed_early == k or self._closes_at_trough(k, intensity_db)):
            self._split_at_trough(k)
            self._peak, self._peak_db = k, intensity_db
            self._trough, self._trough_db = -1, np.inf
        elif intensity_db >= self._peak_db:
            self._peak, self._peak_db = k, intensity_db
            self._trough, self._trough_db = -1, np.inf
        elif intensity_db < self._trough_db:
            self._trough, self._trough_db = k, intensity_db

    def _split_at_trough(self, k: int) -> None:
        """Frame k closes the syllable at the pending trough (emitted now unless close_early did already);
        the next one starts there."""
        if self._emitted_trough != self._trough:
            self.emit(SyllableSpan(self._start, self._trough, self._peak, self._start_at_trough, True))
        self._start_at_trough = True
        self._start = self._trough

    def _rise_needed_db(self) -> float | None:
        """Rise above the pending trough with which an active frame closes the syllable at it; None if the
        trough cannot close it (the syllable is too short, the dip too shallow or too close to the peak)."""
        trough, start = self._trough, self._start
        if trough - start < self.min_frames:
            return None
        prominence = self.config.min_peak_prominence_db
        depth = self._peak_db - self._trough_db
        if depth >= max(prominence, self.config.deep_trough_db):
            return self.config.deep_trough_rise_db
        # a shallow dip splits only a syllable long enough for two, and not right after its peak
        if trough - self._peak < self.radius or trough - start < self.shallow_min_frames or depth < prominence:
            return None
        return self.config.shallow_trough_rise_db

    def _closes_at_trough(self, k: int, intensity_db: float) -> bool:
        """An active frame k with this nucleus level closes the syllable at the pending trough."""
        need = self._rise_needed_db()
        return need is not None and intensity_db - self._trough_db >= need

    def _inactive_closes(self, k: int, intensity_db: float) -> bool:
        """A loud inactive frame k with this nucleus level ends the stretch at the pending trough: it proves
        the rise, as an active frame would, or it is not below the trough and the piece from the trough to
        it is a fragment."""
        need = self._rise_needed_db()
        if need is None:
            return False
        rise = intensity_db - self._trough_db
        return rise >= need or (rise >= 0 and k - self._trough < self.min_frames)

    def close_early(self, frame: int, intensity_floor_db: float, nucleus_floor_db: float,
                    pending: Sequence[tuple[float, float]] = ()) -> None:
        """Emit the syllable closing at the pending trough as soon as the frames after it prove that it
        closes there, whatever their voicing.

        pending: (intensity, nucleus level) of the next frames, whose levels are final but whose voicing is
        not known yet; frame: the frame after them, of which only part of the analysis window may have
        arrived, with lower bounds of its intensity and nucleus curve (the sums over the samples so far).
        Each pending frame must be loud and either prove the rise (it closes the syllable, voiced or not) or
        lie between trough and peak less than min_syllable_s after the trough: then, unvoiced, it ends the
        stretch at the trough (the rest is a fragment), and voiced it leaves the trough pending.
        The bounds prove that the last frame closes it if it is loud and the rise condition holds.  These
        conditions only get truer as the bounds grow, so pushing the frames later closes the syllable the
        same way (without emitting it again): the same syllables, sooner."""
        if not self.awaits_rise or frame != self._index + 1 + len(pending):
            return
        need = self._rise_needed_db()
        if need is None:
            return
        silence_db, decay_db = self.config.silence_threshold_db, self._reference_decay_db
        reference = self.reference_db
        for k, (level, nucleus) in enumerate(pending, self._index + 1):  # exact: what push_frame will see
            reference = max(level, reference - decay_db)
            if not level > reference - silence_db:
                return  # quiet: the stretch ends at a transition
            if nucleus - self._trough_db >= need:
                self._emit_early()
                return
            if not (self._trough_db <= nucleus < self._peak_db and k - self._trough < self.min_frames):
                return  # a new trough or peak, or a syllable-long rest: the outcome depends on its voicing
        # the bounds are compared EARLY_MARGIN_DB lower: the frame's final intensity, with the window mean
        # removed by expanding the square, can round a little below a bound under a large DC offset
        intensity_floor_db -= EARLY_MARGIN_DB
        # active: louder than the reference it updates, minus the silence threshold (see push_frame)
        if not intensity_floor_db > reference - decay_db - silence_db:
            return
        if nucleus_floor_db - EARLY_MARGIN_DB - self._trough_db >= need:
            self._emit_early()
            self._closed_early = frame

    def _emit_early(self) -> None:
        self.emit(SyllableSpan(self._start, self._trough, self._peak, self._start_at_trough, True))
        self._emitted_trough = self._trough

    def end_before(self, frame: int) -> None:
        """The next frame is known to be inactive (unvoiced) before its intensity is: close the open stretch
        at it now, unless its levels may still prove the rise after a pending trough (then the syllable ends
        at the trough: push_frame decides).  Pushing that frame later then only updates the running
        reference, so the syllables are the same as without this call, only emitted a little earlier."""
        if not self._in_run or frame != self._index + 1:
            return
        if self._trough >= 0 and self._emitted_trough == self._trough:
            # close_early proved that this frame, unvoiced, ends the stretch at the trough: the rest is a fragment
            self._split_at_trough(frame)
            self._close_run(frame)
        elif not (self._trough >= 0 and self._trough_may_close()):
            self._close_run(frame)

    def _trough_may_close(self) -> bool:
        """Some next frame could close the syllable at the pending trough (its length conditions hold)."""
        return self._rise_needed_db() is not None

    def _close_run(self, end: int) -> None:
        self._in_run = False
        if end - self._start >= self.min_frames:  # a short last piece after a trough is a fragment: dropped
            self.emit(SyllableSpan(self._start, end, self._peak, self._start_at_trough, False))

    def finish(self) -> None:
        """End of stream: close the open stretch."""
        if self._in_run:
            self._close_run(self._index + 1)
