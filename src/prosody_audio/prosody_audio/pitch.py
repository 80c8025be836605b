"""F0 by the autocorrelation method of Boersma (1993), as Praat's "To Pitch (ac)" (Levine 2009, section 4.1).

Per frame (Boersma 1993; Praat's Sound_to_Pitch.cpp and Pitch_pathFinder):
  1. take a window of 3 periods of the pitch floor around the frame centre, subtract the local mean (over
     one longest period to each side), multiply by a Hanning window;
  2. autocorrelation r_a(tau) through the power spectrum (FFT), normalised to r_a(0), and divided by the
     window's own normalised autocorrelation r_w(tau):  r_x(tau) = r_a(tau) / r_w(tau)  (Boersma's key step);
  3. local maxima of r_x above half the voicing threshold are candidates: lag by parabolic interpolation,
     strength R by windowed-sinc interpolation of r_x there (values above 1, caused by short windows, are
     reflected: R -> 1/R); the strongest max_candidates - 1, with an octave-cost bonus for high F, are kept;
  4. local scores: the unvoiced candidate gets  v + max(0, 2 - (local_peak/global_peak) / (s / (1 + v)))
     (v voicing threshold, s silence threshold), a voiced one  R - octave_cost * log2(ceiling / F);
  5. a Viterbi path through the candidates with transition costs voiced_unvoiced_cost and
     octave_jump_cost * |log2(F1 / F2)|, both scaled by 0.01 s / time step as Praat does.

Everything is vectorised over batches of frames with numpy FFTs.  The per-frame scalar steps (picking the
candidates from r_x, one Viterbi step, the live states of the online path) run in the compiled module
`_kernels` (_kernels.c) when it is built, and in the numpy/Python code below otherwise; both compute the same
(test_pitch.py compares them on real speech).  `viterbi_path` decides a whole signal at
once (offline), `OnlineViterbi` decides each frame as soon as all surviving paths agree on it, or at the
latest a fixed number of frames after it arrived (online).
"""

from __future__ import annotations

import functools
import itertools
import math
import operator
import sys
from collections import deque
from dataclasses import dataclass

import numpy as np

from prosody_audio.compiled import kernels as _kernels
from prosody_audio.config import ProsodyConfig

PERIODS_PER_WINDOW = 3.0  # Praat's value for "To Pitch (ac)" without "very accurate"
INTERPOLATION_DEPTH = 0.5  # fraction of the window over which lags are examined (Praat, AC_HANNING)
SINC_TABLE_STEPS = 1024  # phase resolution of the tabulated sinc weights
SINC_DEPTH = 8  # half-width (in lags) of the windowed-sinc interpolation of r_x
# numpy.fft (pocketfft, as scipy.fft, without scipy's ~0.4 s import) is fastest on float32 batches of a few
# dozen frames; larger batches are cut into blocks of this many
FFT_BLOCK_FRAMES = 32


def fast_even_length(n: int) -> int:
    """Smallest even length >= n whose prime factors are 2, 3 and 5 only (fast for pocketfft)."""
    m = max(2, n + n % 2)
    while True:
        k = m
        for p in (2, 3, 5):
            while k % p == 0:
                k //= p
        if k == 1:
            return m
        m += 2


def compiled_fft_length(needed: int, lags: int) -> int:
    """The shortest transform of the compiled autocorrelation (_kernels.c) of at least `needed` points: a power
    of two, or three times one when the `lags` wanted fit in its first third (at 44.1 and 48 kHz 3072 points
    instead of 4096, at 22.05 kHz 1536 instead of 2048)."""
    power = 1 << max(2, (needed - 1).bit_length())
    third = power // 4  # 3 * third = 0.75 power: the only multiple of three of a power of two between
    return 3 * third if 3 * third >= needed and lags <= third and third >= 4 else power


@functools.cache
def _sinc_weights() -> tuple[np.ndarray, np.ndarray, list[list[float]]]:
    """Lag offsets and the raised-cosine windowed sinc weights for fractional phases 0, 1/N, ..., 1 (shared
    by all instances: building it costs about a millisecond)."""
    offsets = np.arange(-SINC_DEPTH + 1, SINC_DEPTH + 1)
    d = np.arange(SINC_TABLE_STEPS + 1)[:, None] / SINC_TABLE_STEPS - offsets[None, :]
    table = np.sinc(d) * (0.5 + 0.5 * np.cos(np.pi * d / (SINC_DEPTH + 0.5)))
    table.setflags(write=False)
    return offsets, table, table.tolist()


@functools.cache
def _hanning_window(window_length: int, nfft: int, max_lag: int) -> tuple[np.ndarray, ...]:
    """Praat's Hanning window, its autocorrelation r_w (lags 0..max_lag, normalised to r_w(0) = 1), both in
    single precision, and 1 / r_w in single precision: shared by every analysis with this geometry (building
    them is a good part of the cost of analysing a short file)."""
    j = np.arange(1, window_length + 1, dtype=np.float64)
    window = 0.5 - 0.5 * np.cos(2.0 * np.pi * j / (window_length + 1))
    spectrum = np.fft.rfft(window, nfft)
    window_r = np.fft.irfft(spectrum.real**2 + spectrum.imag**2, nfft)[: max_lag + 1]
    window_r = window_r / window_r[0]
    arrays = (window, window_r, window.astype(np.float32), window_r.astype(np.float32),
              (1.0 / window_r).astype(np.float32))
    for array in arrays:
        array.setflags(write=False)
    return arrays


@dataclass(frozen=True)
class PitchCandidates:
    """Candidates of a batch of frames; voiced slots with frequency 0 are empty.

    frequency_hz, strength: shape (n_frames, max_candidates - 1); relative_peak: local peak / global peak.
    """

    frequency_hz: np.ndarray
    strength: np.ndarray
    relative_peak: np.ndarray


class AutocorrelationPitch:
    """Candidate extraction for one sample rate (steps 1-3 above); window geometry as in Praat."""

    def __init__(self, sample_rate: float, config: ProsodyConfig) -> None:
        # a decimated signal's rate need not be an integer (decimation.py: 44100 / 5 = 8820, 22050 / 2 ...)
        self.sample_rate = int(sample_rate) if float(sample_rate).is_integer() else float(sample_rate)
        self.config = config
        fs = float(sample_rate)
        nsamp_window = math.floor(PERIODS_PER_WINDOW / config.pitch_floor_hz * fs)
        self.half_window = nsamp_window // 2 - 1
        self.window_length = 2 * self.half_window
        nsamp_period = math.floor(fs / config.pitch_floor_hz)
        self.period = nsamp_period  # local mean over one longest period to each side
        self.half_period = nsamp_period // 2 + 1  # local peak over half a period to each side
        self.max_lag_r = math.floor(self.window_length * INTERPOLATION_DEPTH)  # "brent_ixmax"
        maximum_lag = min(math.floor(self.window_length / PERIODS_PER_WINDOW) + 2, self.window_length)
        self.lag_hi = min(maximum_lag, self.max_lag_r)  # candidate lags i < lag_hi
        self.lag_lo = max(2, math.floor(fs / config.pitch_ceiling_hz))  # lower lags give F >= ceiling
        # any FFT length >= window + max lag avoids circular wrap-around; Praat uses a power of two
        self.nfft = fast_even_length(self.window_length + self.max_lag_r + 1)  # for r_w at lags 0..max_lag_r
        self._top_lag = min(self.max_lag_r, self.lag_hi + SINC_DEPTH)  # the last lag the sinc step reaches
        # the frames' autocorrelation is needed at lags 0.._top_lag only: a shorter transform, still exact
        self.nfft_frames = fast_even_length(self.window_length + self._top_lag + 1)
        # the compiled autocorrelation takes a power of two or three times one (_kernels.c)
        self._nfft_compiled = compiled_fft_length(self.window_length + self._top_lag + 1, self._top_lag + 1)
        self.window, self.window_r, self.window32, self.window_r32, self.inverse_window_r32 = _hanning_window(
            self.window_length, self.nfft, self.max_lag_r)
        self._sinc_offsets, self._sinc_table, self._sinc_rows = _sinc_weights()
        self._sinc_offset_list = self._sinc_offsets.tolist()
        # samples needed on each side of a frame centre (window and local mean)
        self.reach = max(self.half_window, self.period)
        peak_lo = max(0, self.half_window - self.half_period)
        peak_hi = min(self.window_length, self.half_window + self.half_period)
        self._peak_slice = slice(peak_lo, peak_hi)
        self.n_slots = config.max_candidates - 1
        self._three = np.array([-1, 0, 1])
        # A frame whose unvoiced score (step 4) beats the best possible voiced one (strength <= 1) by more
        # than two voiced/unvoiced transitions is unvoiced on every optimal path: its candidates cannot
        # matter, so they are not computed (silence costs no FFT; the path is exactly the same).
        v, s = config.voicing_threshold, config.silence_threshold
        vuv = config.voiced_unvoiced_cost * 0.01 / config.time_step_s
        self.always_unvoiced_below = max(0.0, (1.0 + v - 2.0 * vuv) * s / (1.0 + v)) if s > 0 else 0.0
        self._single_buffer = np.zeros(self.nfft_frames, dtype=np.float32)  # zero tail stays zero
        # numpy's stubs type FFT outputs as double precision; the transforms run in the buffers' precision
        self._spectrum: np.ndarray = np.empty(self.nfft_frames // 2 + 1, dtype=np.complex64)
        self._power = np.empty(self.nfft_frames // 2 + 1, dtype=np.complex64)
        self._ac: np.ndarray = np.empty(self.nfft_frames, dtype=np.float32)
        self._r = np.empty(self.max_lag_r + 1, dtype=np.float32)
        self._floor_lag_ratio = config.pitch_floor_hz / fs  # log2(floor/F) = log2(lag * floor / fs)
        self._pick_args = (self.lag_lo, self.lag_hi, 0.5 * config.voicing_threshold, config.octave_cost,
                           self._floor_lag_ratio, self.n_slots, self._sinc_table, SINC_TABLE_STEPS, SINC_DEPTH,
                           self.max_lag_r, float(self.sample_rate), float(config.pitch_ceiling_hz))

    def frame_samples(self, samples: np.ndarray, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Windows (n, window_length) and local means (n,) for frame centres (indices into `samples`).

        `samples` must extend `self.reach` samples beyond every centre (callers pad with zeros).
        Praat's convention: the window of a frame at sample position c spans [c + 1 - h, c + h].
        Frames are returned in single precision (all later steps run in float32 for speed).
        """
        x32 = samples.astype(np.float32, copy=False)
        starts = centres + 1 - self.half_window
        if centres.size <= 4:  # online: a frame or two per push; slicing is cheaper than a strided view
            frames = np.stack([x32[s : s + self.window_length] for s in starts.tolist()]) if centres.size else \
                np.zeros((0, self.window_length), dtype=np.float32)
        else:
            frames = np.lib.stride_tricks.sliding_window_view(x32, self.window_length)[starts]
        if self.period <= self.half_window:  # the mean's span lies inside the window: sum the frame
            span = frames[:, self.half_window - self.period : self.half_window + self.period]
            local_mean = span.sum(axis=1, dtype=np.float64) / (2 * self.period)
        else:
            csum = np.concatenate(([0.0], np.cumsum(samples, dtype=np.float64)))
            local_mean = (csum[centres + 1 + self.period] - csum[centres + 1 - self.period]) / (2 * self.period)
        return frames, local_mean

    def candidates_at(self, samples: np.ndarray, centres: np.ndarray, global_peak: float | np.ndarray
                      ) -> PitchCandidates:
        """`candidates` of the frames centred at `centres` (indices into `samples`, which must extend
        `self.reach` beyond each): `frame_samples` and `candidates`, with the compiled kernels straight from
        the signal (no frame matrix: each sample is read once per frame instead of copied first)."""
        n = centres.size
        if _kernels is None or n == 0 or self.period > self.half_window:
            frames, local_mean = self.frame_samples(samples, centres)
            return self.candidates(frames, local_mean, global_peak)
        x32 = np.ascontiguousarray(samples, dtype=np.float32)
        starts = np.ascontiguousarray(centres + 1 - self.half_window, dtype=np.int64)
        slots = self.n_slots
        freq, strength, relative = np.zeros((n, slots)), np.zeros((n, slots)), np.empty(n)
        # the local mean over one longest period to each side of the centre: inside the window (frame_samples)
        _kernels.signal_candidates(
            x32, starts, self.half_window - self.period, 2 * self.period,
            np.ascontiguousarray(np.broadcast_to(np.asarray(global_peak, dtype=np.float64), (n,))),
            self.window32, self._peak_slice.start, self._peak_slice.stop, self.always_unvoiced_below,
            self.inverse_window_r32, self._nfft_compiled, freq, strength, relative, *self._pick_args)
        return PitchCandidates(freq, strength, relative)

    def candidates(self, frames: np.ndarray, local_mean: np.ndarray, global_peak: float | np.ndarray
                   ) -> PitchCandidates:
        """Steps 1-3 for a batch of raw frames (n, window_length); global_peak: one value or one per
        frame (online: the running peak)."""
        n = frames.shape[0]
        slots = self.n_slots
        if _kernels is not None and n and frames.dtype == np.float32:  # every step below in one compiled call
            freq_c, strength_c, relative_c = np.zeros((n, slots)), np.zeros((n, slots)), np.empty(n)
            _kernels.batch_candidates(
                np.ascontiguousarray(frames), np.ascontiguousarray(local_mean, dtype=np.float64),
                np.ascontiguousarray(np.broadcast_to(np.asarray(global_peak, dtype=np.float64), (n,))),
                self.window32, self._peak_slice.start, self._peak_slice.stop, self.always_unvoiced_below,
                self.inverse_window_r32, self._nfft_compiled, freq_c, strength_c, relative_c, *self._pick_args)
            return PitchCandidates(freq_c, strength_c, relative_c)
        mean32 = local_mean[:, None].astype(np.float32)
        centre_part = (frames[:, self._peak_slice] - mean32) * self.window32[self._peak_slice]
        local_peak = np.abs(centre_part).max(axis=1) if n else np.zeros(0)
        peak = np.broadcast_to(np.asarray(global_peak, dtype=np.float64), (n,))
        relative_peak = np.where(peak > 0, np.minimum(local_peak / np.where(peak > 0, peak, 1.0), 1.0), 0.0)
        freq = np.zeros((n, slots))
        strength = np.zeros((n, slots))
        # frames too quiet to ever be on a voiced path need no autocorrelation (see always_unvoiced_below)
        busy = np.nonzero(relative_peak >= self.always_unvoiced_below)[0]
        if busy.size == 0:
            return PitchCandidates(freq, strength, relative_peak)
        if busy.size < n:
            frames, mean32, local_peak = frames[busy], mean32[busy], local_peak[busy]
        ac = self._autocorrelation(frames - mean32)
        energy = ac[:, :1]
        silent = (energy[:, 0] <= 0.0) | (local_peak == 0.0)
        r = ac / (np.where(energy > 0, energy, 1.0) * self.window_r32[: self._top_lag + 1])
        r[silent] = 0.0
        if _kernels is not None:
            _kernels.pick_candidates(r, r.shape[1], freq, strength, busy, *self._pick_args)
            return PitchCandidates(freq, strength, relative_peak)
        lo, hi = self.lag_lo, self.lag_hi
        centre = r[:, lo:hi]
        left = r[:, lo - 1 : hi - 1]
        right = r[:, lo + 1 : hi + 1]
        threshold = 0.5 * self.config.voicing_threshold
        is_max = (centre > threshold) & (centre > left) & (centre >= right)
        rows, cols = np.nonzero(is_max)
        if rows.size == 0:
            return PitchCandidates(freq, strength, relative_peak)
        lag_i = cols + lo
        y = r[rows[:, None], lag_i[:, None] + self._three].astype(np.float64)  # r at lags i-1, i, i+1
        dr = 0.5 * (y[:, 2] - y[:, 0])
        d2r = 2.0 * y[:, 1] - y[:, 0] - y[:, 2]
        d2r[d2r <= 0] = np.inf  # no curvature: keep the integer lag
        lag = lag_i + dr / d2r
        first_strength = y[:, 1] + 0.5 * dr * dr / d2r
        first_strength = np.where(first_strength > 1.0, 1.0 / first_strength, first_strength)
        # keep the strongest (slots) maxima per frame, with high frequencies favoured (octave cost)
        score = first_strength - self.config.octave_cost * np.log2(lag * self._floor_lag_ratio)
        if busy.size == 1:
            order = np.argsort(-score, kind="stable")
        else:
            order = np.lexsort((-score, rows))
        rows, lag = rows[order], lag[order]
        rank = np.arange(rows.size) - np.searchsorted(rows, rows, side="left")
        keep = rank < slots
        rows, lag = rows[keep], lag[keep]
        refined_lag, refined_strength = self._refine(r, rows, lag)
        refined_strength = np.where(refined_strength > 1.0, 1.0 / refined_strength, refined_strength)
        f = self.sample_rate / refined_lag
        ok = (f < self.config.pitch_ceiling_hz) & (f > 0)
        rows, f, refined_strength = rows[ok], f[ok], refined_strength[ok]
        rank = np.arange(rows.size) - np.searchsorted(rows, rows, side="left")  # voiced slots stay a prefix
        freq[busy[rows], rank] = f
        strength[busy[rows], rank] = refined_strength
        return PitchCandidates(freq, strength, relative_peak)

    def _autocorrelation(self, centred: np.ndarray) -> np.ndarray:
        """Autocorrelation of the windowed frames (n, window_length), lags 0.._top_lag, through the power
        spectrum.  Single precision: r_x needs ~1e-4 relative accuracy, float32 FFTs give ~1e-6."""
        n = centred.shape[0]
        nfft, lags = self.nfft_frames, self._top_lag + 1
        out = np.empty((n, lags), dtype=np.float32)
        rows = min(n, FFT_BLOCK_FRAMES)
        padded = np.zeros((rows, nfft), dtype=np.float32)  # zero tail stays zero
        spectrum: np.ndarray = np.empty((rows, nfft // 2 + 1), dtype=np.complex64)
        ac: np.ndarray = np.empty((rows, nfft), dtype=np.float32)
        for first in range(0, n, FFT_BLOCK_FRAMES):
            block = centred[first : first + FFT_BLOCK_FRAMES]
            m = block.shape[0]
            np.multiply(block, self.window32, out=padded[:m, : self.window_length])
            np.fft.rfft(padded[:m], axis=1, out=spectrum[:m])
            np.multiply(spectrum[:m], spectrum[:m].conj(), out=spectrum[:m])  # |X|^2, imaginary part 0
            np.fft.irfft(spectrum[:m], nfft, axis=1, out=ac[:m])
            out[first : first + m] = ac[:m, :lags]
        return out

    def candidate_lists(self, frame: np.ndarray, local_mean: float, global_peak: float
                        ) -> tuple[list[float], list[float], float]:
        """`candidates` for a single frame (online hot path): the same steps with Python scalars where numpy's
        per-call overhead would dominate, and preallocated FFT buffers.  Returns (frequencies, strengths,
        relative_peak), strongest first."""
        if _kernels is not None and frame.dtype == np.float64 and frame.flags.c_contiguous:
            return _kernels.frame_candidates(frame, local_mean, global_peak, self.window32, self._peak_slice.start,
                                             self._peak_slice.stop, self.always_unvoiced_below,
                                             self.inverse_window_r32, self._nfft_compiled, *self._pick_args)
        buf = self._single_buffer
        windowed = buf[: self.window_length]
        np.subtract(frame, np.float32(local_mean), out=windowed)
        windowed *= self.window32
        local_peak = float(np.abs(windowed[self._peak_slice]).max())
        relative_peak = min(local_peak / global_peak, 1.0) if global_peak > 0 else 0.0
        if relative_peak < self.always_unvoiced_below:
            return [], [], relative_peak
        top = self._top_lag
        if _kernels is not None:  # numpy.fft builds its plan on every call: 3-4x the cost of the transform
            ac = self._ac[: top + 1]
            _kernels.autocorrelation(windowed, self._nfft_compiled, ac)
        else:
            spectrum = np.fft.rfft(buf, out=self._spectrum)
            np.multiply(spectrum, spectrum.conj(), out=self._power)  # |X|^2 (imaginary part 0)
            ac = np.fft.irfft(self._power, self.nfft_frames, out=self._ac)
        energy = float(ac[0])
        if energy <= 0.0 or local_peak == 0.0:
            return [], [], relative_peak
        lo, hi = self.lag_lo, self.lag_hi
        r = np.multiply(ac[: top + 1], self.inverse_window_r32[: top + 1], out=self._r[: top + 1])
        r *= np.float32(1.0 / energy)
        if _kernels is not None:
            compiled_freqs, compiled_strengths = _kernels.pick_row_lists(r, *self._pick_args)
            return compiled_freqs, compiled_strengths, relative_peak
        centre = r[lo:hi]
        is_max = (centre > 0.5 * self.config.voicing_threshold) & (centre > r[lo - 1 : hi - 1]) & (
            centre >= r[lo + 1 : hi + 1])
        found = np.flatnonzero(is_max)
        if found.size == 0:
            return [], [], relative_peak
        octave_cost = self.config.octave_cost
        values = r.tolist()  # Python floats: a handful of candidates is cheaper without numpy calls
        scored = []
        for i in (found + lo).tolist():
            y0, y1, y2 = values[i - 1], values[i], values[i + 1]
            dr = 0.5 * (y2 - y0)
            d2r = 2.0 * y1 - y0 - y2
            if d2r <= 0:
                d2r = math.inf
            lag = i + dr / d2r
            first = y1 + 0.5 * dr * dr / d2r
            if first > 1.0:
                first = 1.0 / first
            scored.append((first - octave_cost * math.log2(lag * self._floor_lag_ratio), lag))
        scored.sort(key=lambda item: -item[0])
        freqs: list[float] = []
        strengths: list[float] = []
        for _, lag in scored[: self.n_slots]:
            # _sinc_interpolate for one lag, with the same weight table and summation order
            base = math.floor(lag)
            weights = self._sinc_rows[round((lag - base) * SINC_TABLE_STEPS)]
            first_lag = base - SINC_DEPTH + 1
            if first_lag >= 0 and base + SINC_DEPTH <= self.max_lag_r:
                strength = sum(map(operator.mul, weights, values[first_lag : base + SINC_DEPTH + 1]))
            else:  # near lag 0 (mirrored) or the end of r (cut off, as Praat)
                strength = 0.0
                for w, o in zip(weights, self._sinc_offset_list, strict=True):
                    j = abs(base + o)
                    if j <= self.max_lag_r:
                        strength += w * values[j]
            f = self.sample_rate / lag
            if 0 < f < self.config.pitch_ceiling_hz:
                freqs.append(f)
                strengths.append(1.0 / strength if strength > 1.0 else strength)
        return freqs, strengths, relative_peak

    def _sinc_interpolate(self, r: np.ndarray, rows: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Windowed-sinc interpolation of r_x (symmetric in the lag) at fractional lags x, as Praat's
        NUM_interpolate_sinc: sinc(d) * (1 + cos(pi d / (depth + 1/2))) / 2 over 2 * depth lags.

        The weights depend only on the fractional part of x; they come from a table with 1/1024-sample
        steps (the value at a maximum changes by ~1e-7 from that rounding)."""
        base = np.floor(x).astype(np.int64)
        weights = self._sinc_table[np.rint((x - base) * SINC_TABLE_STEPS).astype(np.int64)]
        idx = np.abs(base[:, None] + self._sinc_offsets[None, :])
        weights = np.where(idx > self.max_lag_r, 0.0, weights)  # Praat stops at the end of r
        values = r[rows[:, None], np.minimum(idx, self.max_lag_r)]
        return np.einsum("ij,ij->i", values, weights)

    def _refine(self, r: np.ndarray, rows: np.ndarray, lag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Strength at the parabolic maximum by sinc interpolation (Praat's first pass, NUM_interpolate_sinc).

        Praat then maximises the sinc interpolation with Brent's method (depth 700); that moves the lag by
        hundredths of a sample, i.e. F0 by < 0.01 semitone, and is skipped here for speed.
        """
        return lag, self._sinc_interpolate(r, rows, lag)


def local_scores(cands: PitchCandidates, config: ProsodyConfig) -> tuple[np.ndarray, np.ndarray]:
    """Per-state local scores (step 4 of the module docstring) and state frequencies; state 0 is unvoiced.

    Returns (delta, freq) of shape (n, 1 + slots); empty voiced slots get -inf.
    """
    v = config.voicing_threshold
    s = config.silence_threshold
    f = cands.frequency_hz
    if _kernels is not None and f.dtype == np.float64 and f.flags.c_contiguous and cands.strength.flags.c_contiguous:
        delta, freq = np.empty((f.shape[0], f.shape[1] + 1)), np.empty((f.shape[0], f.shape[1] + 1))
        _kernels.local_scores(f, cands.strength, np.ascontiguousarray(cands.relative_peak, dtype=np.float64), v, s,
                              config.octave_cost, config.pitch_ceiling_hz, delta, freq)
        return delta, freq
    if s > 0:
        unvoiced = v + np.maximum(0.0, 2.0 - cands.relative_peak / (s / (1.0 + v)))
    else:
        unvoiced = np.full(cands.relative_peak.shape, v)
    present = f > 0
    voiced = cands.strength - config.octave_cost * np.log2(config.pitch_ceiling_hz / np.where(present, f, 1.0))
    voiced[~present] = -np.inf
    delta = np.concatenate((unvoiced[:, None], voiced), axis=1)
    freq = np.concatenate((np.zeros((f.shape[0], 1)), f), axis=1)
    return delta, freq


class PathCosts:
    """One Viterbi step of Praat's Pitch_pathFinder (step 5), for lists of states (state 0 = unvoiced).

    Most frames have only a few candidates, where plain Python beats numpy's per-call overhead; larger
    frames use numpy.  Both give the same result.
    """

    SMALL = 120  # states(prev) * states(cur) up to which the pure-Python step is faster (measured)

    def __init__(self, config: ProsodyConfig) -> None:
        correction = 0.01 / config.time_step_s  # Praat scales the costs to a 10 ms time step
        self.jump = config.octave_jump_cost * correction
        self.vuv = config.voiced_unvoiced_cost * correction
        # no transition costs more: candidates lie below the ceiling and (with interpolation) well above half
        # the floor
        octaves = math.log2(2.0 * config.pitch_ceiling_hz / config.pitch_floor_hz)
        self.max_transition = max(self.vuv, self.jump * octaves)
        # log2 F of any candidate lies in [log_lo, log_hi] (the span of max_transition)
        self.log_lo = math.log2(0.5 * config.pitch_floor_hz)
        self.log_hi = math.log2(config.pitch_ceiling_hz)

    def live_states(self, score: list[float], log_f: list[float]) -> set[int]:
        """States of the newest frame that can still be on the best path: those that are the best
        predecessor of at least one possible next state (unvoiced, or voiced at any F in the candidate
        range).  The others can never be chosen by a back pointer, so the path cannot pass through them.

        A state more than max_transition below the best one is never live (the best state reaches any next
        state at most that much dearer).  All voiced-to-voiced costs are tents of one slope
        (jump * |log2 F1 - log2 F2|), so a voiced state s is the best predecessor of some voiced next state
        iff it is at F = F_s, where its advantage over every other tent is largest.  The unvoiced state (cost
        vuv to any voiced next state) is iff v_0 - vuv reaches the minimum over the range of the upper
        envelope of the voiced tents; that minimum is bounded below by the envelope at the range ends and,
        between neighbouring tents, by the lower of the two where they cross.  Ties count as live.
        """
        if _kernels is not None:
            return set(_kernels.live_states(score, log_f, self.vuv, self.jump, self.max_transition, self.log_lo,
                                            self.log_hi))
        n = len(score)
        if n == 1:
            return {0}
        vuv, jump = self.vuv, self.jump
        v0 = score[0]
        best_voiced = max(score[1:])
        floor = max(v0, best_voiced) - self.max_transition
        voiced = [s for s in range(1, n) if score[s] >= floor]
        live: set[int] = set()
        if v0 >= best_voiced - vuv:
            live.add(0)  # best predecessor of an unvoiced next state
        elif v0 >= floor:
            tents = sorted([(log_f[s], score[s]) for s in voiced])
            lower = max(v - jump * (lf - self.log_lo) for lf, v in tents)  # envelope at the range ends
            lower = min(lower, max(v - jump * (self.log_hi - lf) for lf, v in tents))
            for (la, va), (lb, vb) in itertools.pairwise(tents):
                gap = jump * (lb - la)
                lower = min(lower, max(0.5 * (va + vb - gap), va - gap, vb - gap))
            if v0 - vuv >= lower:
                live.add(0)
        from_unvoiced = v0 - vuv  # any voiced next state reached from the unvoiced state
        for s in voiced:
            vs = score[s]
            if vs < from_unvoiced:
                continue
            ls = log_f[s]
            for b in voiced:
                vb = score[b]
                if vb > vs and vs < vb - jump * abs(log_f[b] - ls):
                    break
            else:
                live.add(s)
        return live

    def step(self, score: list[float], log_prev: list[float], delta_cur: list[float], log_cur: list[float]
             ) -> tuple[list[float], list[int]]:
        """New scores of the current states and the best previous state of each."""
        if _kernels is not None:
            return _kernels.path_step(score, log_prev, delta_cur, log_cur, self.jump, self.vuv, False)
        kp, kc = len(score), len(delta_cur)
        if kp == 1:  # previous frame unvoiced only: every state comes from it
            s0 = score[0]
            return [s0 + delta_cur[0]] + [s0 - self.vuv + d for d in delta_cur[1:]], [0] * kc
        if kc == 1:  # current frame unvoiced only
            best, arg = score[0], 0
            for i in range(1, kp):
                value = score[i] - self.vuv
                if value > best:
                    best, arg = value, i
            return [best + delta_cur[0]], [arg]
        if kp * kc <= self.SMALL:
            jump, vuv = self.jump, self.vuv
            new_score: list[float] = []
            back: list[int] = []
            for j in range(kc):
                if j == 0:
                    best, arg = score[0], 0
                    for i in range(1, kp):
                        value = score[i] - vuv
                        if value > best:
                            best, arg = value, i
                else:
                    best, arg = score[0] - vuv, 0
                    lj = log_cur[j]
                    for i in range(1, kp):
                        value = score[i] - jump * abs(log_prev[i] - lj)
                        if value > best:
                            best, arg = value, i
                new_score.append(best + delta_cur[j])
                back.append(arg)
            return new_score, back
        lp = np.asarray(log_prev)
        lc = np.asarray(log_cur)
        cost = self.jump * np.abs(lp[:, None] - lc[None, :])
        cost[0, :] = self.vuv
        cost[:, 0] = self.vuv
        cost[0, 0] = 0.0
        total = np.asarray(score)[:, None] - cost
        best_i = total.argmax(axis=0)
        values = total[best_i, np.arange(kc)] + np.asarray(delta_cur)
        return values.tolist(), best_i.tolist()


def frame_states(freqs: list[float], strengths: list[float], relative_peak: float, config: ProsodyConfig
                 ) -> tuple[list[float], list[float], list[float]]:
    """`local_scores` + `state_lists` for one frame of `candidate_lists`: (deltas, log2 F, F) of its states."""
    v = config.voicing_threshold
    s = config.silence_threshold
    if _kernels is not None:  # the same arithmetic in one call (the online hot path)
        return _kernels.frame_states(freqs, strengths, relative_peak, v, s, config.octave_cost,
                                     math.log2(config.pitch_ceiling_hz))
    unvoiced = v + max(0.0, 2.0 - relative_peak / (s / (1.0 + v))) if s > 0 else v
    log_ceiling = math.log2(config.pitch_ceiling_hz)
    logs = [0.0] + [math.log2(f) for f in freqs]
    deltas = [unvoiced] + [st - config.octave_cost * (log_ceiling - lf)
                           for st, lf in zip(strengths, logs[1:], strict=True)]
    return deltas, logs, [0.0, *freqs]


def state_lists(delta: np.ndarray, freq: np.ndarray) -> tuple[list[list[float]], list[list[float]]]:
    """Per frame: local strengths of its states and log2 of their frequencies (state 0 unvoiced, log 0)."""
    counts = np.sum(np.isfinite(delta), axis=1)
    log_f = np.log2(np.where(freq > 0, freq, 1.0))
    d_rows, l_rows = delta.tolist(), log_f.tolist()
    c = counts.tolist()
    return [row[:k] for row, k in zip(d_rows, c, strict=True)], [row[:k] for row, k in zip(l_rows, c, strict=True)]


def viterbi_path(delta: np.ndarray, freq: np.ndarray, config: ProsodyConfig) -> np.ndarray:
    """Best path over a whole signal (Praat's Pitch_pathFinder); returns F0 per frame, NaN where unvoiced."""
    n = delta.shape[0]
    if n == 0:
        return np.zeros(0)
    costs = PathCosts(config)
    deltas, logs = state_lists(delta, freq)
    score = deltas[0]
    back: list[list[int]] = [[0] * len(score)]
    for t in range(1, n):
        score, b = costs.step(score, logs[t - 1], deltas[t], logs[t])
        back.append(b)
    state = max(range(len(score)), key=score.__getitem__)
    path = np.empty(n, dtype=np.int64)
    for t in range(n - 1, -1, -1):
        path[t] = state
        state = back[t][state]
    f0 = freq[np.arange(n), path]
    return np.where(f0 > 0, f0, np.nan)


class BatchViterbi:
    """The exact path of `OnlineViterbi(config, max_lag_frames=sys.maxsize).push_batch` / `flush` (offline,
    in batches of frames, decided as soon as all live paths have merged) on arrays, in the compiled
    kernels: the back pointers of the undecided frames are one int32 matrix instead of a list per frame.
    Only with `_kernels` built (`exact_path` picks the list-based decoder otherwise)."""

    def __init__(self, config: ProsodyConfig) -> None:
        if _kernels is None:
            raise RuntimeError("BatchViterbi needs prosody_audio._kernels (not built): use OnlineViterbi")
        self._costs = PathCosts(config)
        self._score = np.zeros(0)  # the newest frame's normalised scores and log2 F of its states
        self._log_prev = np.zeros(0)
        self._backs = np.zeros((0, 0), dtype=np.int32)  # undecided frames, oldest first
        self._freqs = np.zeros((0, 0))

    def push_batch(self, delta: np.ndarray, freq: np.ndarray) -> list[float]:
        """Add frames (n, K) (`local_scores`); return the F0s (NaN unvoiced) of the frames decided now."""
        assert _kernels is not None
        n, k = delta.shape
        if n == 0:
            return []
        delta = np.ascontiguousarray(delta, dtype=np.float64)
        log_f = np.log2(np.where(freq > 0, freq, 1.0))
        backs = np.zeros((n, k), dtype=np.int32)
        first = 0
        if self._score.size == 0:  # the first frame: its local scores are the path scores
            count = int(np.isfinite(delta[0]).cumprod().sum())
            self._score, self._log_prev = delta[0, :count].copy(), log_f[0, :count].copy()
            first = 1
        if first < n:
            score = np.empty(k)
            count = _kernels.path_batch(self._score, self._log_prev, delta[first:], log_f[first:],
                                        self._costs.jump, self._costs.vuv, score, backs[first:])
            self._score, self._log_prev = score[:count], log_f[-1, :count].copy()
        self._backs = np.concatenate((self._backs, backs)) if self._backs.size else backs
        self._freqs = np.concatenate((self._freqs, freq)) if self._freqs.size else np.asarray(freq, dtype=np.float64)
        return self._decide(final=False)

    def flush(self) -> np.ndarray:
        """Decide all remaining frames along the best path (end of the signal)."""
        if self._score.size == 0 or len(self._backs) == 0:
            return np.zeros(0)
        return np.asarray(self._decide(final=True), dtype=np.float64)

    def _decide(self, final: bool) -> list[float]:
        assert _kernels is not None
        costs = self._costs
        states = np.empty(len(self._backs), dtype=np.int64)
        count = _kernels.path_decide(self._score, self._log_prev, self._backs, costs.vuv, costs.jump,
                                     costs.max_transition, costs.log_lo, costs.log_hi, final, states)
        if count == 0:
            return []
        f0 = self._freqs[np.arange(count), states[:count]]
        self._backs, self._freqs = self._backs[count:], self._freqs[count:]
        return np.where(f0 > 0, f0, np.nan).tolist()


def exact_path(config: ProsodyConfig) -> BatchViterbi | OnlineViterbi:
    """The offline decoder of the exact pitch path: on arrays in the compiled kernels when built, else the
    list-based online decoder without its fixed-lag fallback (the same path)."""
    return BatchViterbi(config) if _kernels is not None else OnlineViterbi(config, max_lag_frames=sys.maxsize)


class OnlineViterbi:
    """Online Viterbi with partial traceback: a frame is decided as soon as the best paths into every live
    current state pass through the same state at that frame (from then on no future frame can change it,
    so the decision equals the offline path), and at the latest `max_lag_frames` after it arrived, from
    the best current state (fixed-lag fallback).  Clear speech coalesces within a few frames; ambiguous
    stretches (octave competition) wait longer instead of committing early to a wrong octave.

    Live states (`PathCosts.live_states`) are those that are the best predecessor of some possible next
    state; without the fixed-lag fallback the online path equals the offline one exactly.

    Voicing is often settled before the frequency: when no live path passes through the unvoiced state of
    an undecided frame, that frame will be decided voiced whatever octave wins (`voiced_pending`, the
    leading undecided frames known to be voiced; an unvoiced consensus is a single state, i.e. a decision).
    `provisional_f0` gives the undecided frames' F0 along the best current path (what the fixed-lag
    fallback would decide now)."""

    def __init__(self, config: ProsodyConfig, max_lag_frames: int) -> None:
        self.config = config
        self.max_lag_frames = int(max_lag_frames)
        self._costs = PathCosts(config)
        self.reset()

    def reset(self) -> None:
        self._score: list[float] = []
        self._log_prev: list[float] = []
        self._back: deque[list[int]] = deque()  # back pointers of the undecided frames (oldest first)
        self._freqs: deque[list[float]] = deque()
        self._first_state: int | None = None  # decided state of the frame before the oldest undecided one
        self.voiced_pending = 0  # leading undecided frames on which every live path is voiced

    def push(self, delta: np.ndarray, freq: np.ndarray) -> np.ndarray:
        """Add frames (n, K); return F0 (NaN unvoiced) of the frames decided by them, oldest first."""
        decided: list[float] = []
        deltas, logs = state_lists(delta, freq)
        freq_rows = freq.tolist()
        for t in range(len(deltas)):
            decided += self.push_states(deltas[t], logs[t], freq_rows[t][: len(deltas[t])])
        return np.asarray(decided, dtype=np.float64)

    def push_states(self, deltas: list[float], logs: list[float], freqs: list[float]) -> list[float]:
        """Add one frame's states; return the F0s (NaN unvoiced) of the frames this decided, oldest first."""
        self._advance(deltas, logs, freqs)
        return self._decide()

    def push_batch(self, delta: np.ndarray, freq: np.ndarray) -> list[float]:
        """Add frames (n, K) and decide once, after the last of them (offline, in batches): the decisions of
        `push` when no fixed-lag fallback would have been needed inside the batch, with one traceback per
        batch instead of one per frame."""
        deltas, logs = state_lists(delta, freq)
        freq_rows = freq.tolist()
        if _kernels is not None and deltas:  # the steps of _advance in one call
            first = 0
            if not self._score:
                self._advance(deltas[0], logs[0], freq_rows[0][: len(deltas[0])])
                first = 1
            if first < len(deltas):
                self._score, backs = _kernels.path_forward(self._score, self._log_prev, deltas[first:], logs[first:],
                                                           self._costs.jump, self._costs.vuv)
                self._back.extend(backs)
                self._log_prev = logs[-1]
                self._freqs.extend(row[: len(d)] for row, d in zip(freq_rows[first:], deltas[first:], strict=True))
        else:
            for t in range(len(deltas)):
                self._advance(deltas[t], logs[t], freq_rows[t][: len(deltas[t])])
        return self._decide() if deltas else []

    def _advance(self, deltas: list[float], logs: list[float], freqs: list[float]) -> None:
        if not self._score:
            self._score = deltas
            self._back.append([0] * len(deltas))
        elif _kernels is not None:  # the step and the normalisation below in one call
            self._score, back = _kernels.path_step(self._score, self._log_prev, deltas, logs, self._costs.jump,
                                                   self._costs.vuv, True)
            self._back.append(back)
        else:
            score, back = self._costs.step(self._score, self._log_prev, deltas, logs)
            top = max(score)
            self._score = [v - top for v in score]  # keep the numbers small on endless streams
            self._back.append(back)
        self._log_prev = logs
        self._freqs.append(freqs)

    def _decide(self) -> list[float]:
        n = len(self._back)
        # trace the live current states back; find the newest frame where their paths have merged
        states = self._costs.live_states(self._score, self._log_prev)
        merged_at = -1
        merged_state = -1
        voiced = [False] * n  # undecided frames whose live paths all avoid the unvoiced state (0)
        for t in range(n - 1, -1, -1):
            if len(states) == 1:
                merged_at, merged_state = t, next(iter(states))
                break
            voiced[t] = 0 not in states
            if t == 0:
                break
            back_t = self._back[t]
            states = {back_t[s] for s in states}
        if merged_at < 0 and n > self.max_lag_frames:
            # fallback: decide the frames older than the lag from the best current state
            merged_at = n - 1 - self.max_lag_frames
            state = max(range(len(self._score)), key=self._score.__getitem__)
            for t in range(n - 1, merged_at, -1):
                state = self._back[t][state]
            merged_state = state
        known = 0
        for t in range(merged_at + 1, n):
            if not voiced[t]:
                break
            known += 1
        self.voiced_pending = known
        if merged_at < 0:
            return []
        path = [merged_state]
        for t in range(merged_at, 0, -1):
            path.append(self._back[t][path[-1]])
        path.reverse()
        out = []
        for state in path:
            f = self._freqs.popleft()[state]
            self._back.popleft()
            out.append(f if f > 0 else math.nan)
        return out

    def provisional_f0(self) -> list[float]:
        """F0 (NaN unvoiced) of the undecided frames, oldest first, along the path into the best current
        state: final for frames the paths have merged on, provisional for the others."""
        if not self._back:
            return []
        state = max(range(len(self._score)), key=self._score.__getitem__)
        out = [0.0] * len(self._back)
        for t in range(len(self._back) - 1, -1, -1):
            out[t] = self._freqs[t][state]
            state = self._back[t][state]
        return [f if f > 0 else math.nan for f in out]

    def flush(self) -> np.ndarray:
        """Decide all remaining frames along the best path (end of stream)."""
        if not self._score or not self._freqs:
            return np.zeros(0)
        state = max(range(len(self._score)), key=self._score.__getitem__)
        states = [state]
        for t in range(len(self._back) - 1, 0, -1):
            state = self._back[t][state]
            states.append(state)
        states.reverse()
        out = [fr[s] for fr, s in zip(self._freqs, states, strict=True)]
        self._back.clear()
        self._freqs.clear()
        self.voiced_pending = 0
        return np.array([f if f > 0 else math.nan for f in out], dtype=np.float64)
