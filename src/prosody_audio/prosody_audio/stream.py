"""Prosody of a speech signal, offline (`analyze`) and online (`ProsodyStream`) (Levine 2009, chapter 4).

Frame grid: frame k is centred on audio time t_k = k * time_step_s (k = 0, 1, ... while t_k lies within the
signal), so offline and online tracks share one clock.  Pitch windows reaching outside the signal see zeros;
intensity windows are clipped to the signal (as Praat).

Online, a frame is final once every sample under its windows has been pushed (pitch: 20 ms after its
centre at 75 Hz; intensity: 30 ms with the default truncated window) and its pitch has been decided by the
path (usually within a few frames, at most `pitch_path_max_lag_s` later).  The progressive segmenter
(syllables.py) does not wait for the pitch decision: it needs a frame's intensity and voicing only, and
takes the voicing of an undecided frame as soon as it is settled (no surviving path unvoiced there) or,
at the latest `segment_unvoicing_lag_s` (after a voiced frame) or `segment_voicing_lag_s` (after an unvoiced
one) after the frame, from the best current path; a syllable ending at a voiced-to-unvoiced transition is
closed as soon as that voicing is known, before the unvoiced frame's intensity (unless a trough is
pending that the frame's levels may still close the syllable at), and one ending at a trough as soon as
the levels of the frames after the trough (final ones, and lower bounds of the next frame's from its
window's samples pushed so far) prove that it ends there whatever their voicing (syllables.py): up to
10 ms before that window is complete, and without waiting for the path to settle those frames' voicing.
A syllable is emitted as soon as its closing boundary is decided; its mean F0 and dF0/dt then use the
decided F0 of its frames and, for its last frames whose pitch is still undecided (known voiced), their F0
on the best current path (provisional: where the path later switches octave on those frames the message's
mean F0 differs from the one over the decided track; bench/bench_prosody_latency.py counts them: on the
shared real speech one syllable of 74 at 16 kHz, 4 of 303 over four grid offsets, all the same TIMIT
syllable whose decided track jumps from 111 to 219 Hz in its last frames, up to 7.5 semitones).  Mean
intensity uses final values (intensity needs no decision).

Differences between online and offline, by design: the silence threshold of the pitch tracker is relative to
the running peak of the samples pushed so far (offline: the global peak, as Praat), the intensity silence
threshold is relative to the running maximum intensity (offline: the global maximum), both slowly
forgetting (running_peak_decay_db_per_s, so one loud bang does not silence a live stream for good), and the
pitch path is decided online (partial traceback with a maximum lag) instead of over the whole signal.

Non-finite samples (NaN, +/-inf) are replaced by 0 and counted in `nonfinite_samples`; they never reach the
analysis.  Input must be one-dimensional (mono); anything else raises ValueError.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from prosody_audio.audio_io import FILE_BLOCK_FRAMES, AudioFile
from prosody_audio.compiled import kernels as _kernels
from prosody_audio.config import ProsodyConfig
from prosody_audio.decimation import SearchGrid, decimate_at, decimation_factor
from prosody_audio.features import SyllableFeatures, span_features, syllable_features
from prosody_audio.intensity import SILENT_DB, GaussianIntensity
from prosody_audio.pitch import (
    AutocorrelationPitch,
    OnlineViterbi,
    exact_path,
    frame_states,
    local_scores,
    state_lists,
)
from prosody_audio.syllables import ProgressiveSegmenter, SyllableSpan, segment_offline

__all__ = ["FrameBlock", "OfflineAnalyzer", "ProsodyAnalysis", "ProsodyConfig", "ProsodyStream", "Syllable", "analyze",
           "analyze_file", "analyze_online", "analyze_online_file"]

OFFLINE_BATCH_FRAMES = 512  # frames per batch: bounds memory and keeps the frame matrices in cache


@dataclass(frozen=True)
class Syllable:
    """One syllable; times in seconds of audio time from the stream start (sections 4.1-4.2).

    start_s/end_s are the boundaries (at an intensity trough: the trough frame's time; at a voiced/unvoiced
    or silence transition: half a time step before the first frame that changed), peak_s the intensity
    peak.  mean_f0_hz is NaN without voiced frames, mean_df0_dt_hz_per_s with fewer than two adjacent
    voiced frames.  decided_at_s: audio time of the last sample pushed when the syllable was emitted.
    Since section 4.2 puts a boundary at every voiced/unvoiced transition and syllables are the voiced
    stretches between them, voiced_fraction is 1 for every syllable this package emits (unvoiced
    consonants and pauses lie between syllables).
    """

    start_s: float
    end_s: float
    peak_s: float
    mean_f0_hz: float
    mean_df0_dt_hz_per_s: float
    mean_intensity_db: float
    voiced_fraction: float
    decided_at_s: float


@dataclass(frozen=True)
class FrameBlock:
    """Per-frame tracks at 1 / time_step_s (100 Hz by default): F0 in Hz (NaN unvoiced), intensity in dB."""

    times_s: np.ndarray
    f0_hz: np.ndarray
    intensity_db: np.ndarray
    voiced: np.ndarray

    @staticmethod
    def empty() -> FrameBlock:
        return FrameBlock(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool))

    @staticmethod
    def concatenate(blocks: list[FrameBlock]) -> FrameBlock:
        if not blocks:
            return FrameBlock.empty()
        return FrameBlock(
            np.concatenate([b.times_s for b in blocks]),
            np.concatenate([b.f0_hz for b in blocks]),
            np.concatenate([b.intensity_db for b in blocks]),
            np.concatenate([b.voiced for b in blocks]),
        )

    def __len__(self) -> int:
        return int(self.times_s.size)


_EMPTY_BLOCK = FrameBlock.empty()  # returned by pushes that finalise no frame (its arrays are never written)


@dataclass(frozen=True)
class ProsodyAnalysis:
    """Result of `analyze`: frame tracks and syllables of a whole signal."""

    frames: FrameBlock
    syllables: list[Syllable]
    sample_rate: int
    nonfinite_samples: int = 0
    config: ProsodyConfig = field(default_factory=ProsodyConfig)


def _as_mono(samples: np.ndarray) -> tuple[np.ndarray, int]:
    raw = np.asarray(samples)
    if raw.dtype.kind not in "fb" and raw.size:  # integer PCM would be analysed 90 dB too loud
        raise ValueError(f"samples: expected floating-point samples in [-1, 1], got dtype {raw.dtype} "
                         "(scale integer PCM to [-1, 1] first, e.g. audio_io.decode_pcm)")
    x = raw.astype(np.float64, copy=False)
    if x.ndim != 1:
        raise ValueError(f"samples: expected a 1-D mono array, got shape {x.shape}")
    if math.isfinite(np.add.reduce(x)):  # a NaN or inf makes the sum non-finite (so may an overflow: then check)
        return x, 0
    finite = np.isfinite(x)
    if finite.all():
        return x, 0
    return np.where(finite, x, 0.0), int(x.size - np.count_nonzero(finite))


def _frame_centres(first: int, count: int, time_step_s: float, sample_rate: int) -> np.ndarray:
    k = np.arange(first, first + count, dtype=np.float64)
    return np.floor(k * time_step_s * sample_rate + 1e-6).astype(np.int64)


def _frame_count(n_samples: int, time_step_s: float, sample_rate: int) -> int:
    """Frames whose centre lies on a sample of the signal."""
    if n_samples <= 0:
        return 0
    return math.floor((n_samples - 1) / sample_rate / time_step_s + 1e-9) + 1


def _make_syllable(span: SyllableSpan, first_frame: int, f0: Sequence[float], intensity: Sequence[float],
                   config: ProsodyConfig, decided_at_s: float, feats: SyllableFeatures | None = None) -> Syllable:
    """Syllable from a span of absolute frame indices; f0/intensity start at absolute frame first_frame."""
    if feats is None:
        a, b = span.start - first_frame, span.end - first_frame
        feats = syllable_features(f0[a:b], intensity[a:b], config.time_step_s)
    step = config.time_step_s
    return Syllable(
        start_s=max(0.0, (span.start - (0.0 if span.start_at_trough else 0.5)) * step),  # never before 0
        end_s=(span.end - (0.0 if span.end_at_trough else 0.5)) * step,
        peak_s=span.peak * step,
        mean_f0_hz=feats.mean_f0_hz,
        mean_df0_dt_hz_per_s=feats.mean_df0_dt_hz_per_s,
        mean_intensity_db=feats.mean_intensity_db,
        voiced_fraction=feats.voiced_fraction,
        decided_at_s=decided_at_s,
    )


def _nucleus_intensity(sample_rate: int, config: ProsodyConfig) -> GaussianIntensity:
    """The segmentation's curve: intensity of the pre-emphasised signal, which has no DC to subtract."""
    return GaussianIntensity(sample_rate, dataclasses.replace(config, subtract_mean=False))


class OfflineAnalyzer:
    """`analyze` of a signal handed over in blocks, in memory bounded by the block size: samples are kept
    only while a frame window still needs them, and the pitch path is decided as soon as all its surviving
    paths have merged (checked once per batch of frames: the same path as a Viterbi search over the whole
    signal, `pitch.viterbi_path`, without holding every frame's candidates).  The per-frame tracks (100 Hz)
    and the syllables are the output.

    global_peak: the largest |sample - mean| of the whole signal (Praat's reference for the pitch silence
    threshold), known before the analysis starts (a file's is found by a first pass, `audio_io.AudioFile`).
    """

    def __init__(self, sample_rate: int, config: ProsodyConfig, global_peak: float) -> None:
        config.validate()
        config.check_sample_rate(sample_rate)
        self.config = config
        self.sample_rate = int(sample_rate)
        self.global_peak = float(global_peak)
        # the candidates are searched on the low-passed signal kept every D-th sample (decimation.py)
        self._decimation = decimation_factor(self.sample_rate, config.pitch_ceiling_hz) \
            if config.decimate_pitch_search else 1
        self._pitch = AutocorrelationPitch(self.sample_rate / self._decimation, config)
        self._intensity = GaussianIntensity(self.sample_rate, config)
        self._nucleus_curve = _nucleus_intensity(self.sample_rate, config)
        # samples (full rate) a frame needs on each side: its pitch window in decimated samples, plus the filter
        # the running peak covers the samples up to the end of a frame's full-rate pitch window, as ProsodyStream's
        self._peak_reach = AutocorrelationPitch(self.sample_rate, config).reach if self._decimation > 1 else \
            self._pitch.reach
        self._grid = SearchGrid(self._decimation, self._peak_reach, self._pitch.reach)
        self._reach = max(self._grid.reach_before if self._decimation > 1 else self._pitch.reach,
                          self._intensity.reach) + 1
        self._viterbi = exact_path(config)  # no fixed-lag fallback: the path of a whole-signal search
        self._buffer = np.zeros(self._reach)  # zeros before the signal: pitch windows there see silence
        self._buffer_start = -self._reach  # sample index of _buffer[0]
        self._n = 0
        self._next_frame = 0
        self._f0: list[list[float]] = []
        self._levels: list[np.ndarray] = []
        self._nucleus: list[np.ndarray] = []  # the segmentation's curve (pre-emphasised intensity)
        self._peak_decay = 10.0 ** (-config.running_peak_decay_db_per_s * config.time_step_s / 20.0)
        self._running_peak = 0.0  # as ProsodyStream's, when praat_silence_reference is off
        self._peak_upto = 0
        self.nonfinite_samples = 0

    @property
    def buffered_samples(self) -> int:
        """Samples held for frame windows (bounded by a batch of frames plus a pushed block)."""
        return int(self._buffer.size)

    def push(self, samples: np.ndarray) -> None:
        """Add the next samples of the signal (1-D, float in [-1, 1])."""
        x, n_bad = _as_mono(samples)
        self.nonfinite_samples += n_bad
        self._buffer = np.concatenate((self._buffer, x))
        self._n += x.size
        ready = _frame_count(self._n - self._reach, self.config.time_step_s, self.sample_rate)
        while ready - self._next_frame >= OFFLINE_BATCH_FRAMES:
            self._analyse(OFFLINE_BATCH_FRAMES)
        keep_from = int(_frame_centres(self._next_frame, 1, self.config.time_step_s, self.sample_rate)[0]) - self._reach
        drop = keep_from - self._buffer_start
        if drop > 0:
            self._buffer = self._buffer[drop:]
            self._buffer_start = keep_from

    def finish(self) -> ProsodyAnalysis:
        """End of the signal: analyse the last frames, decide the rest of the path, segment the syllables."""
        config = self.config
        n_frames = _frame_count(self._n, config.time_step_s, self.sample_rate)
        self._buffer = np.concatenate((self._buffer, np.zeros(self._reach)))
        while self._next_frame < n_frames:
            self._analyse(min(OFFLINE_BATCH_FRAMES, n_frames - self._next_frame))
        self._f0.append(self._viterbi.flush().tolist())
        f0 = np.array([f for part in self._f0 for f in part], dtype=np.float64)
        intensity_db = np.concatenate(self._levels) if self._levels else np.zeros(0)
        nucleus_db = np.concatenate(self._nucleus) if self._nucleus else np.zeros(0)
        voiced = np.isfinite(f0)
        times = np.arange(n_frames) * config.time_step_s
        spans = segment_offline(intensity_db, voiced, config, nucleus_db)
        feats = span_features(f0, intensity_db, np.array([s.start for s in spans], dtype=np.int64),
                              np.array([s.end for s in spans], dtype=np.int64), config.time_step_s)
        decided = self._n / self.sample_rate
        syllables = [_make_syllable(s, 0, [], [], config, decided, f) for s, f in zip(spans, feats, strict=True)]
        return ProsodyAnalysis(FrameBlock(times, f0, intensity_db, voiced), syllables, self.sample_rate,
                               self.nonfinite_samples, config)

    def _running_peaks(self, centres: np.ndarray) -> np.ndarray:
        """ProsodyStream's running peak (decayed max |x| up to the end of each frame's pitch window) for
        frames centred at these buffer indices, for a whole batch at once.

        The stream's recursion P_j = max(d P_(j-1), M_j) (M_j: max |x| over the samples new to frame j, d the
        per-frame decay) is  P_j = d^j max(d P_(-1), max_(i<=j) M_i d^(-i)):  one cumulative maximum in the
        log domain (equal to the stream's values up to rounding); with the compiled kernels the recursion itself.
        """
        start = self._peak_upto - self._buffer_start
        ends = np.maximum(centres + self._peak_reach + 1, start)  # frame j adds samples [ends[j-1], ends[j])
        if _kernels is not None and self._buffer.flags.c_contiguous:  # the stream's recursion itself, in C
            out = np.empty(centres.size)
            self._running_peak = _kernels.running_peaks(self._buffer, start, np.ascontiguousarray(ends, np.int64),
                                                        self._running_peak, self._peak_decay, out)
            self._peak_upto = int(ends[-1]) + self._buffer_start
            return out
        if ends[-1] <= start:
            decay = self._peak_decay ** np.arange(1, centres.size + 1)
            out = self._running_peak * decay
            self._running_peak = float(out[-1])
            return out
        magnitude = np.abs(self._buffer[start : ends[-1]])
        begins = np.concatenate(([start], ends[:-1]))
        new = ends > begins
        maxima = np.zeros(centres.size)
        maxima[new] = np.maximum.reduceat(magnitude, begins[new] - start)
        log_decay = math.log(self._peak_decay)
        steps = np.arange(centres.size)
        with np.errstate(divide="ignore"):  # log 0 = -inf: no new sample, or a silent start
            shifted = np.log(maxima) - steps * log_decay
            carried = math.log(self._running_peak) + log_decay if self._running_peak > 0 else -math.inf
        out = np.exp(steps * log_decay + np.maximum(np.maximum.accumulate(shifted), carried))
        self._running_peak = float(out[-1])
        self._peak_upto = int(ends[-1]) + self._buffer_start
        return out

    def _analyse(self, count: int) -> None:
        """Pitch candidates, path and intensity of the next `count` frames, from the samples they need only
        (so a batch costs the same wherever it lies in a long signal)."""
        centres = _frame_centres(self._next_frame, count, self.config.time_step_s, self.sample_rate)
        centres -= self._buffer_start
        lo = int(centres[0]) - self._reach
        seg = self._buffer[lo : int(centres[-1]) + self._reach + 1]
        local = centres - lo
        peak: float | np.ndarray = self.global_peak
        if not self.config.praat_silence_reference:
            peak = self._running_peaks(centres)
        if self._decimation == 1:
            cands = self._pitch.candidates_at(seg.astype(np.float32), local, peak)
        else:  # decimated samples lie at signal positions 0, D, 2D, ... (decimation.SearchGrid)
            d = self._decimation
            to_signal = lo + self._buffer_start  # seg index + to_signal = signal index
            index = self._grid.search_indices(local + to_signal)
            first = int(index[0]) - self._pitch.reach - 1  # decimated index of low[0]
            low = decimate_at(seg, first * d - to_signal, int(index[-1]) + self._pitch.reach + 2 - first, d)
            cands = self._pitch.candidates_at(low, index - first, peak)
        delta, freq = local_scores(cands, self.config)
        self._f0.append(self._viterbi.push_batch(delta, freq))
        first_sample = -self._buffer_start - lo  # signal sample 0 and its end, in seg's indices
        levels, nucleus = self._intensity.frames_and_emphasized_db(
            seg, local, first_sample, first_sample + self._n, self._nucleus_curve, self.config.nucleus_preemphasis)
        self._levels.append(levels)
        self._nucleus.append(nucleus)
        self._next_frame += count


def analyze(samples: np.ndarray, sample_rate: int, config: ProsodyConfig | None = None) -> ProsodyAnalysis:
    """Offline analysis of a whole mono signal: pitch (full Viterbi path), intensity, syllables."""
    config = config or ProsodyConfig()
    config.validate()
    config.check_sample_rate(sample_rate)
    x, n_bad = _as_mono(samples)
    mean = x.mean() if x.size else 0.0  # max |x - mean| without two signal-sized temporaries (the same value)
    analyzer = OfflineAnalyzer(sample_rate, config, float(max(x.max() - mean, mean - x.min())) if x.size else 0.0)
    # blocks of about one batch of frames: each push copies the held samples once, whatever the rate
    block = max(FILE_BLOCK_FRAMES, math.ceil(OFFLINE_BATCH_FRAMES * config.time_step_s * sample_rate))
    for first in range(0, x.size, block):
        analyzer.push(x[first : first + block])
    analyzer.nonfinite_samples = n_bad
    return analyzer.finish()


def analyze_file(audio: AudioFile, config: ProsodyConfig | None = None) -> ProsodyAnalysis:
    """`analyze` of an open file, decoded block by block (bounded memory for any length).  The pitch
    silence reference is the file's peak after DC removal (`AudioFile.peak`), which `analyze` of the same
    samples gets as well up to the mean of the cleaned samples (zero unless clipping moved it)."""
    analyzer = OfflineAnalyzer(audio.sample_rate, config or ProsodyConfig(), audio.peak)
    for block in audio.blocks():
        analyzer.push(block)
    return analyzer.finish()


class ProsodyStream:
    """Online prosody: push mono samples in chunks of any size, get finalised frames and finished syllables.

    Pitch candidates of a frame are computed as soon as its pitch window is complete, its intensity as soon
    as the intensity window is complete; the frame is final when its pitch has also been decided by the
    fixed-lag path (`latency_s` after its centre).  After `finish()` the stream is closed; `reset()` starts
    a new one (e.g. a new utterance or speaker).
    """

    def __init__(self, sample_rate: int, config: ProsodyConfig | None = None) -> None:
        self.config = config or ProsodyConfig()
        self.config.validate()
        self.config.check_sample_rate(sample_rate)
        self.sample_rate = int(sample_rate)
        # the candidates are searched on the low-passed signal kept every D-th sample, as offline
        self._decimation = decimation_factor(self.sample_rate, self.config.pitch_ceiling_hz) \
            if self.config.decimate_pitch_search else 1
        self._pitch = AutocorrelationPitch(self.sample_rate / self._decimation, self.config)
        # input samples a frame's pitch needs after its centre: the full-rate window's (decimation.SearchGrid);
        # the running peak spans them too, as offline
        self._pitch_reach = AutocorrelationPitch(self.sample_rate, self.config).reach if self._decimation > 1 else \
            self._pitch.reach
        self._grid = SearchGrid(self._decimation, self._pitch_reach, self._pitch.reach)
        self._filter_half = self._grid.filter_half
        self._intensity = GaussianIntensity(self.sample_rate, self.config)
        self._nucleus_curve = _nucleus_intensity(self.sample_rate, self.config)
        self._pad = max(self._grid.reach_before if self._decimation > 1 else self._pitch.reach,
                        self._intensity.reach) + 1
        lag = max(0, round(self.config.pitch_path_max_lag_s / self.config.time_step_s))
        self._viterbi = OnlineViterbi(self.config, lag)
        self._voicing_lag = max(0, round(self.config.segment_voicing_lag_s / self.config.time_step_s))
        self._unvoicing_lag = max(0, round(self.config.segment_unvoicing_lag_s / self.config.time_step_s))
        self._segmenter = ProgressiveSegmenter(self.config, self._on_span)
        self._peak_decay = 10.0 ** (-self.config.running_peak_decay_db_per_s * self.config.time_step_s / 20.0)
        self.reset()

    @property
    def latency_s(self) -> float:
        """Longest audio time from a frame's centre until it is final: window reach + maximum path lag
        (the pitch path usually decides within a few frames; see window_latency_s for the lower bound)."""
        pitch = (self._pitch_reach + 1) / self.sample_rate + self._viterbi.max_lag_frames * self.config.time_step_s
        return max(pitch, (self._intensity.reach + 1) / self.sample_rate)

    @property
    def window_latency_s(self) -> float:
        """Shortest audio time from a frame's centre until it can be final: its analysis windows' reach."""
        return (max(self._pitch_reach, self._intensity.reach) + 1) / self.sample_rate

    @property
    def buffered_samples(self) -> int:
        """Samples held for analysis windows (bounded: a few hundred ms of audio, whatever the stream length)."""
        return int(self._buffer.size)

    def reset(self) -> None:
        """Forget everything: the next sample pushed is audio time 0."""
        self._viterbi.reset()
        self._segmenter.reset()
        # buffer of samples; absolute sample index of buffer[0] (negative: leading zero padding)
        self._buffer = np.zeros(self._pad)
        self._buffer_start = -self._pad
        # decimated signal (decimation > 1): sample m lies at input position m * D; _low[0] is sample _low_start
        self._low_start = -((self._pad - self._filter_half) // self._decimation)
        self._low = np.zeros(0)
        self._n_pushed = 0
        self._next_pitch = 0  # next frame whose pitch candidates are computed
        self._next_level = 0  # next frame whose intensity is computed
        self._running_peak = 0.0  # decayed max |x| of the samples before absolute index _peak_upto
        self._peak_upto = 0
        self._final_frames = 0  # frames finalised (pitch decided and intensity known) so far
        self._segmented = 0  # frames fed to the segmenter (intensity and voicing known) so far
        self._segment_voicing: list[bool] = []  # voicing chosen for frames _segmented, _segmented + 1, ...
        self._voiced_before = False  # voicing chosen for the frame before the first unchosen one
        self._hist_first = 0  # absolute frame index of _hist_f0[0] and _hist_db[0]
        self._hist_f0: list[float] = []  # decided pitch of frames _hist_first, _hist_first + 1, ...
        self._hist_db: list[float] = []  # intensity of frames _hist_first, _hist_first + 1, ...
        self._hist_nucleus: list[float] = []  # the segmentation's curve (pre-emphasised intensity), same frames
        self._out_syllables: list[Syllable] = []
        self._finished = False
        self.nonfinite_samples = 0

    def push(self, samples: np.ndarray) -> tuple[list[Syllable], FrameBlock]:
        """Add samples (1-D, float in [-1, 1]); returns syllables finished and frames finalised by them."""
        if self._finished:
            raise RuntimeError("ProsodyStream.push after finish(): call reset() to start a new stream")
        x, n_bad = _as_mono(samples)
        self.nonfinite_samples += n_bad
        if x.size:
            self._buffer = np.concatenate((self._buffer, x))
            self._n_pushed += x.size
        self._extend_low()
        n_pitch = self._ready(self._pitch_reach) - self._next_pitch
        n_level = self._ready(self._intensity.reach) - self._next_level
        self._analyse_pitch(n_pitch)
        self._analyse_levels(n_level)
        self._trim_buffer()
        return self._collect(self._finalise(final=False))

    def finish(self) -> tuple[list[Syllable], FrameBlock]:
        """End of stream: analyse the remaining frames and close the last syllable."""
        if self._finished:
            return [], FrameBlock.empty()
        total = _frame_count(self._n_pushed, self.config.time_step_s, self.sample_rate)
        self._buffer = np.concatenate((self._buffer, np.zeros(self._pad)))
        self._extend_low()
        self._analyse_pitch(total - self._next_pitch)
        self._hist_f0.extend(self._viterbi.flush().tolist())
        self._analyse_levels(total - self._next_level)
        self._finished = True
        return self._collect(self._finalise(final=True))

    def _ready(self, reach: int) -> int:
        """Number of frames whose window of this reach lies within the samples pushed so far."""
        last_centre = self._n_pushed - 1 - reach
        return 0 if last_centre < 0 else _frame_count(last_centre + 1, self.config.time_step_s, self.sample_rate)

    def _collect(self, block: FrameBlock) -> tuple[list[Syllable], FrameBlock]:
        out, self._out_syllables = self._out_syllables, []
        return out, block

    def _centre(self, frame: int) -> int:
        """Buffer index of a frame's centre sample."""
        return math.floor(frame * self.config.time_step_s * self.sample_rate + 1e-6) - self._buffer_start

    def _extend_low(self) -> None:
        """Decimate the samples pushed since the last call (every decimated sample whose filter is complete)."""
        d = self._decimation
        if d == 1:
            return
        first = self._low_start + self._low.size
        last = (self._buffer_start + self._buffer.size - 1 - self._filter_half) // d
        if last >= first:
            new = decimate_at(self._buffer, first * d - self._buffer_start, last - first + 1, d)
            self._low = np.concatenate((self._low, new))

    def _pitch_input(self, centre: int) -> tuple[np.ndarray, int]:
        """The signal the candidates are searched on and the index of a frame's centre (buffer index) in it."""
        if self._decimation == 1:
            return self._buffer, centre
        return self._low, self._grid.search_index(centre + self._buffer_start) - self._low_start

    def _analyse_pitch(self, count: int) -> None:
        if count == 1:  # the online hot path: one frame per 10 ms push, Python scalars where possible
            pitch = self._pitch
            c = self._centre(self._next_pitch)
            signal, p = self._pitch_input(c)
            frame = signal[p + 1 - pitch.half_window : p + 1 + pitch.half_window]
            local_mean = float(np.add.reduce(signal[p + 1 - pitch.period : p + 1 + pitch.period])) / (
                2 * pitch.period)
            peak = self._running_peak_one(c)
            freqs, strengths, relative_peak = pitch.candidate_lists(frame, local_mean, peak)
            self._hist_f0 += self._viterbi.push_states(*frame_states(freqs, strengths, relative_peak, self.config))
            self._next_pitch += 1
            self._choose_segment_voicing(final=False)
        elif count > 1:
            centres = _frame_centres(self._next_pitch, count, self.config.time_step_s, self.sample_rate)
            buffer_centres = centres - self._buffer_start
            if self._decimation == 1:
                frames, local_means = self._pitch.frame_samples(self._buffer, buffer_centres)
            else:
                low_centres = self._grid.search_indices(centres) - self._low_start
                frames, local_means = self._pitch.frame_samples(self._low, low_centres)
            cands = self._pitch.candidates(frames, local_means, self._running_peaks(centres - self._buffer_start))
            delta, freq = local_scores(cands, self.config)
            deltas, logs = state_lists(delta, freq)
            freq_rows = freq.tolist()
            for t in range(count):  # frame by frame, so the segmenter's voicing does not depend on chunking
                self._hist_f0 += self._viterbi.push_states(deltas[t], logs[t], freq_rows[t][: len(deltas[t])])
                self._next_pitch += 1
                self._choose_segment_voicing(final=False)

    def _running_peak_one(self, centre: int) -> float:
        """Online "global" peak for the frame centred at buffer index `centre`: the running maximum of |x|
        over the samples up to the end of its pitch window (so the result does not depend on how the signal
        was chunked), decaying by running_peak_decay_db_per_s between frames."""
        start = self._peak_upto - self._buffer_start
        stop = centre + self._pitch_reach + 1
        self._running_peak *= self._peak_decay
        if stop > start:
            self._running_peak = max(self._running_peak, float(np.abs(self._buffer[start:stop]).max()))
            self._peak_upto = stop + self._buffer_start
        return self._running_peak

    def _running_peaks(self, centres: np.ndarray) -> np.ndarray:
        """`_running_peak_one` for increasing frame centres."""
        return np.array([self._running_peak_one(c) for c in centres.tolist()])

    def _analyse_levels(self, count: int) -> None:
        valid_lo = -self._buffer_start if self._buffer_start < 0 else 0  # before 0 there is only padding
        valid_hi = self._n_pushed - self._buffer_start
        emphasis = self.config.nucleus_preemphasis
        if count == 1:
            centre = self._centre(self._next_level)
            self._hist_db.append(self._intensity.frame_db(self._buffer, centre, valid_lo, valid_hi))
            self._hist_nucleus.append(
                self._nucleus_curve.emphasized_frame_db(self._buffer, centre, valid_lo, valid_hi, emphasis))
        elif count > 1:
            centres = _frame_centres(self._next_level, count, self.config.time_step_s, self.sample_rate)
            centres -= self._buffer_start
            self._hist_db.extend(self._intensity.frames_db(self._buffer, centres, valid_lo, valid_hi).tolist())
            self._hist_nucleus.extend(
                self._nucleus_curve.emphasized_db(self._buffer, centres, valid_lo, valid_hi, emphasis).tolist())
        self._next_level += max(0, count)

    def _finalise(self, final: bool) -> FrameBlock:
        """Feed the segmenter every frame whose intensity and voicing are known, return the newly final
        frames (pitch decided and intensity known).

        The segmenter needs only voicing, which the pitch path often settles before the frequency
        (OnlineViterbi.voiced_pending): such frames are fed as voiced before their F0 is decided.
        """
        hist_first = self._hist_first
        n_f0 = hist_first + len(self._hist_f0)
        n_db = hist_first + len(self._hist_db)
        if final:
            self._choose_segment_voicing(final=True)
        voiced = self._segment_voicing
        segment_upto = min(n_db, self._segmented + len(voiced))
        fed = 0
        for k in range(self._segmented, segment_upto):
            self._segmenter.push_frame(self._hist_db[k - hist_first], voiced[fed], self._hist_nucleus[k - hist_first])
            fed += 1
        if fed:
            del voiced[:fed]
            self._segmented = segment_upto
        if voiced and not voiced[0]:
            # the next frame is unvoiced, so inactive whatever its intensity: close the syllable now (unless
            # its levels may still prove the rise after a pending trough)
            self._segmenter.end_before(self._segmented)
        if not final and self._segmenter.awaits_rise:
            # whatever the frames' voicing (known or not): the syllable ending at the trough needs levels only
            self._close_early(n_db)
        if final:
            self._segmenter.finish()
        first = self._final_frames
        upto = min(n_f0, n_db)
        if upto == first and not final:
            self._forget_history()
            return _EMPTY_BLOCK
        self._final_frames = upto
        f0_arr = np.array(self._hist_f0[first - hist_first : upto - hist_first], dtype=np.float64)
        levels = np.array(self._hist_db[first - hist_first : upto - hist_first], dtype=np.float64)
        self._forget_history()
        times = np.arange(first, upto) * self.config.time_step_s
        return FrameBlock(times, f0_arr, levels, np.isfinite(f0_arr))

    def _close_early(self, frame: int) -> None:
        """The frames from the segmenter's next one up to `frame` are not fed yet: their levels are known but
        not their voicing, and of `frame` only the samples so far.  Those levels, with lower bounds of
        `frame`'s intensity and nucleus curve, may already prove that the syllable closes at the pending
        trough whatever the voicing (ProgressiveSegmenter.close_early): emitted before the pitch path has
        settled the voicing, and up to 10 ms before the last window completes."""
        first = self._segmented - self._hist_first
        pending = list(zip(self._hist_db[first : frame - self._hist_first],
                           self._hist_nucleus[first : frame - self._hist_first], strict=True))
        centre = self._centre(frame)
        if centre - self._intensity.half_window < max(1, -self._buffer_start):  # window clipped at the start
            level = nucleus = SILENT_DB  # no bound: only the pending frames' levels can prove it
        else:
            available = self._n_pushed - self._buffer_start
            level = self._intensity.partial_floor_db(self._buffer, centre, available)
            nucleus = self._nucleus_curve.partial_floor_db(self._buffer, centre, available,
                                                           self.config.nucleus_preemphasis)
        self._segmenter.close_early(frame, level, nucleus, pending)

    def _choose_segment_voicing(self, final: bool) -> None:
        """Fix the segmenter's voicing of the next frames, once and for all: decided, known voiced (no live
        path unvoiced there), or the best current path's, segment_voicing_lag_s after the frame
        (segment_unvoicing_lag_s after it when the frame before is voiced: the end of a voiced stretch
        closes a syllable, so it is the one decision the message waits for).  Called after every frame
        given to the pitch path, so that the choice does not depend on how the audio was chunked."""
        n_f0 = self._hist_first + len(self._hist_f0)
        first = self._segmented + len(self._segment_voicing)
        newest = self._next_pitch - 1  # newest frame with pitch candidates
        known = n_f0 + (0 if final else self._viterbi.voiced_pending)
        provisional: list[float] | None = None
        voiced_before = self._voiced_before
        for k in range(first, n_f0 if final else newest + 1):
            if k < n_f0:
                f0 = self._hist_f0[k - self._hist_first]
            elif k < known:
                f0 = 1.0
            elif newest - k >= (self._unvoicing_lag if voiced_before else self._voicing_lag):
                if provisional is None:
                    provisional = self._viterbi.provisional_f0()
                f0 = provisional[k - n_f0]
            else:
                break
            voiced_before = f0 == f0  # NaN != NaN: unvoiced
            self._segment_voicing.append(voiced_before)
        self._voiced_before = voiced_before

    def _trim_buffer(self) -> None:
        oldest = min(self._next_pitch, self._next_level)
        keep_from = math.floor(oldest * self.config.time_step_s * self.sample_rate + 1e-6) - self._pad
        drop = keep_from - self._buffer_start
        if drop > 4 * self._pad:  # amortised: trim in large steps
            self._buffer = self._buffer[drop:].copy()
            self._buffer_start = keep_from
        if self._decimation > 1:  # decimated samples before the oldest pending pitch window are not needed
            centre = math.floor(self._next_pitch * self.config.time_step_s * self.sample_rate + 1e-6)
            drop = self._grid.search_index(centre) - self._pitch.reach - 2 - self._low_start
            if drop > 4 * self._pad // self._decimation:
                self._low = self._low[drop:].copy()
                self._low_start += drop

    def _on_span(self, span: SyllableSpan) -> None:
        """A syllable is emitted as soon as its closing boundary is decided.  Its last frames may still have
        an undecided pitch (known voiced): their F0 enters the features as provisional values, along the
        path into the currently best state (OnlineViterbi.provisional_f0)."""
        f0 = self._hist_f0
        if span.end > self._hist_first + len(f0):
            f0 = f0 + self._viterbi.provisional_f0()
        self._out_syllables.append(_make_syllable(span, self._hist_first, f0, self._hist_db,
                                                  self.config, self._n_pushed / self.sample_rate))

    def _forget_history(self) -> None:
        """Frames before the open syllable (or all, outside speech) are never needed again, once final."""
        open_start = self._segmenter.open_start
        keep_from = self._final_frames if open_start is None else min(open_start, self._final_frames)
        drop = keep_from - self._hist_first
        if drop > 0:
            del self._hist_f0[:drop]
            del self._hist_db[:drop]
            del self._hist_nucleus[:drop]
            self._hist_first = keep_from


def analyze_online(samples: np.ndarray, sample_rate: int, config: ProsodyConfig | None = None,
                   chunk: int = 160) -> tuple[list[Syllable], FrameBlock]:
    """Run a ProsodyStream over a whole signal in fixed chunks (as a live source would deliver it):
    all syllables and frames, for comparing the online analysis with `analyze`."""
    return _stream_blocks([np.asarray(samples)], sample_rate, config, chunk)


def analyze_online_file(audio: AudioFile, config: ProsodyConfig | None = None, chunk: int = 160
                        ) -> tuple[list[Syllable], FrameBlock]:
    """`analyze_online` of an open file, decoded block by block (bounded memory for any length)."""
    return _stream_blocks(audio.blocks(), audio.sample_rate, config, chunk)


def _stream_blocks(blocks: Iterable[np.ndarray], sample_rate: int, config: ProsodyConfig | None, chunk: int
                   ) -> tuple[list[Syllable], FrameBlock]:
    stream = ProsodyStream(sample_rate, config)
    chunk = max(1, chunk)
    syllables: list[Syllable] = []
    blocks_out: list[FrameBlock] = []
    carry = np.zeros(0)
    for block in blocks:
        x = np.concatenate((carry, block)) if carry.size else np.asarray(block)
        whole = x.size - x.size % chunk  # chunks never straddle blocks: the same chunks as one long signal
        for i in range(0, whole, chunk):
            new, frames = stream.push(x[i : i + chunk])
            syllables += new
            if len(frames):
                blocks_out.append(frames)
        carry = x[whole:]
    if carry.size:
        new, frames = stream.push(carry)
        syllables += new
        blocks_out.append(frames)
    new, frames = stream.finish()
    return syllables + new, FrameBlock.concatenate([*blocks_out, frames])
