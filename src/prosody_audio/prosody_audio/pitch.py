"""F0 by the autocorrelation method of Boersma (1993), as Praat's "To Pitch (ac)" (Levine 2009, section 4.1).

Per frame (Boersma 1993, section 3 and Praat's Sound_to_Pitch.cpp):
  1. take a window of 3 periods of the pitch floor around the frame centre, subtract the local mean (over
     one longest period to each side), multiply by a Hanning window;
  2. autocorrelation r_a(tau) through the power spectrum (FFT), normalised to r_a(0), and divided by the
     window's own normalised autocorrelation r_w(tau): r_x(tau) = r_a(tau) / r_w(tau)  (eq. 9 of the paper);
  3. local maxima of r_x above half the voicing threshold are candidates; their lag is refined by parabolic
     and then windowed-sinc interpolation, their strength R is the interpolated r_x (values above 1, caused
     by short windows, are reflected: R -> 1/R);
  4. the unvoiced candidate has strength  v + max(0, 2 - (local_peak/global_peak) / (s / (1 + v)))  with v the
     voicing threshold and s the silence threshold (eq. 23); voiced candidates get R - octave_cost*log2(ceiling/F)
     (eq. 24);
  5. a Viterbi path through the candidates with transition costs voiced_unvoiced_cost and
     octave_jump_cost*|log2(F1/F2)| (eq. 27), both scaled by 0.01 s / time step as Praat does.

Everything is vectorised over batches of frames with numpy FFTs.  `viterbi_path` decides a whole signal at
once (offline), `FixedLagViterbi` decides each frame a fixed number of frames after it arrived (online).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from prosody_audio.config import ProsodyConfig

PERIODS_PER_WINDOW = 3.0  # Praat's value for "To Pitch (ac)" without "very accurate"
INTERPOLATION_DEPTH = 0.5  # fraction of the window over which lags are examined (Praat, AC_HANNING)
SINC_DEPTH = 30  # half-width (in lags) of the windowed-sinc interpolation of r_x


@dataclass(frozen=True)
class PitchCandidates:
    """Candidates of a batch of frames; voiced slots with frequency 0 are empty.

    frequency_hz, strength: shape (n_frames, max_candidates - 1); relative_peak: local peak / global peak.
    """

    frequency_hz: np.ndarray
    strength: np.ndarray
    relative_peak: np.ndarray


class AutocorrelationPitch:
    """Candidate extraction for one sample rate (Boersma 1993 steps 1-3); window geometry as in Praat."""

    def __init__(self, sample_rate: int, config: ProsodyConfig) -> None:
        self.sample_rate = int(sample_rate)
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
        self.nfft = 1 << math.ceil(math.log2(self.window_length * (1.0 + INTERPOLATION_DEPTH)))
        j = np.arange(1, self.window_length + 1, dtype=np.float64)
        self.window = 0.5 - 0.5 * np.cos(2.0 * np.pi * j / (self.window_length + 1))
        spectrum = np.fft.rfft(self.window, self.nfft)
        window_r = np.fft.irfft(spectrum.real**2 + spectrum.imag**2, self.nfft)[: self.max_lag_r + 1]
        self.window_r = window_r / window_r[0]
        # samples needed on each side of a frame centre (window and local mean)
        self.reach = max(self.half_window, self.period)
        peak_lo = max(0, self.half_window - self.half_period)
        peak_hi = min(self.window_length, self.half_window + self.half_period)
        self._peak_slice = slice(peak_lo, peak_hi)
        self.n_slots = config.max_candidates - 1

    def frame_samples(self, samples: np.ndarray, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Windows (n, window_length) and local means (n,) for frame centres (indices into `samples`).

        `samples` must extend `self.reach` samples beyond every centre (callers pad with zeros).
        Praat's convention: the window of a frame at sample position c spans [c + 1 - h, c + h].
        """
        views = np.lib.stride_tricks.sliding_window_view(samples, self.window_length)
        frames = views[centres + 1 - self.half_window]
        csum = np.concatenate(([0.0], np.cumsum(samples)))
        local_mean = (csum[centres + 1 + self.period] - csum[centres + 1 - self.period]) / (2 * self.period)
        return frames, local_mean

    def candidates(self, frames: np.ndarray, local_mean: np.ndarray, global_peak: float) -> PitchCandidates:
        """Boersma steps 1-3 for a batch of raw frames (n, window_length)."""
        n = frames.shape[0]
        slots = self.n_slots
        windowed = (frames - local_mean[:, None]) * self.window
        local_peak = np.abs(windowed[:, self._peak_slice]).max(axis=1) if n else np.zeros(0)
        if global_peak > 0:
            relative_peak = np.minimum(local_peak / global_peak, 1.0)
        else:
            relative_peak = np.zeros(n)
        freq = np.zeros((n, slots))
        strength = np.zeros((n, slots))
        if n == 0:
            return PitchCandidates(freq, strength, relative_peak)
        spectrum = np.fft.rfft(windowed, self.nfft, axis=1)
        ac = np.fft.irfft(spectrum.real**2 + spectrum.imag**2, self.nfft, axis=1)[:, : self.max_lag_r + 1]
        energy = ac[:, :1]
        silent = (energy[:, 0] <= 0.0) | (local_peak == 0.0)
        r = ac / (np.where(energy > 0, energy, 1.0) * self.window_r)
        r[silent] = 0.0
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
        y0 = r[rows, lag_i - 1]
        y1 = r[rows, lag_i]
        y2 = r[rows, lag_i + 1]
        dr = 0.5 * (y2 - y0)
        d2r = 2.0 * y1 - y0 - y2
        safe = np.where(d2r > 0, d2r, 1.0)
        lag = lag_i + np.where(d2r > 0, dr / safe, 0.0)
        first_strength = y1 + np.where(d2r > 0, 0.5 * dr * dr / safe, 0.0)
        first_strength = np.where(first_strength > 1.0, 1.0 / first_strength, first_strength)
        # keep the strongest (slots) maxima per frame, with high frequencies favoured (octave cost)
        score = first_strength + self.config.octave_cost * np.log2(
            self.sample_rate / lag / self.config.pitch_floor_hz
        )
        order = np.lexsort((-score, rows))
        rows, lag, lag_i = rows[order], lag[order], lag_i[order]
        starts = np.searchsorted(rows, rows, side="left")
        rank = np.arange(rows.size) - starts
        keep = rank < slots
        rows, lag, rank = rows[keep], lag[keep], rank[keep]
        refined_lag, refined_strength = self._refine(r, rows, lag)
        refined_strength = np.where(refined_strength > 1.0, 1.0 / refined_strength, refined_strength)
        f = self.sample_rate / refined_lag
        ok = (f < self.config.pitch_ceiling_hz) & (f > 0)
        freq[rows[ok], rank[ok]] = f[ok]
        strength[rows[ok], rank[ok]] = refined_strength[ok]
        return PitchCandidates(freq, strength, relative_peak)

    def _sinc_interpolate(self, r: np.ndarray, rows: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Windowed-sinc interpolation of r_x (symmetric in the lag) at fractional lags x (Praat's
        NUM_interpolate_sinc with a raised-cosine window)."""
        base = np.floor(x).astype(np.int64)
        offsets = np.arange(-SINC_DEPTH + 1, SINC_DEPTH + 1)
        idx = base[:, None] + offsets[None, :]
        d = x[:, None] - idx
        inside = np.abs(idx) <= self.max_lag_r
        idx_c = np.minimum(np.abs(idx), self.max_lag_r)
        values = r[rows[:, None], idx_c]
        weights = np.sinc(d) * (0.5 + 0.5 * np.cos(np.pi * d / (SINC_DEPTH + 0.5)))
        return np.sum(np.where(inside, values * weights, 0.0), axis=1)

    def _refine(self, r: np.ndarray, rows: np.ndarray, lag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Improve the parabolic maximum with one parabola through three sinc-interpolated points."""
        h = 0.1
        xs = np.concatenate((lag - h, lag, lag + h))
        ys = self._sinc_interpolate(r, np.tile(rows, 3), xs).reshape(3, -1)
        dr = 0.5 * (ys[2] - ys[0])
        d2r = 2.0 * ys[1] - ys[0] - ys[2]
        step = np.where(d2r > 0, h * dr / np.where(d2r > 0, d2r, 1.0), 0.0)
        x1 = lag + np.clip(step, -0.5, 0.5)
        return x1, self._sinc_interpolate(r, rows, x1)


def local_scores(cands: PitchCandidates, config: ProsodyConfig) -> tuple[np.ndarray, np.ndarray]:
    """Per-state local strengths (eqs. 23-24) and state frequencies; state 0 is unvoiced.

    Returns (delta, freq) of shape (n, 1 + slots); empty voiced slots get -inf.
    """
    v = config.voicing_threshold
    s = config.silence_threshold
    if s > 0:
        unvoiced = v + np.maximum(0.0, 2.0 - cands.relative_peak / (s / (1.0 + v)))
    else:
        unvoiced = np.full(cands.relative_peak.shape, v)
    f = cands.frequency_hz
    present = f > 0
    with np.errstate(divide="ignore"):
        voiced = np.where(
            present,
            cands.strength - config.octave_cost * np.log2(config.pitch_ceiling_hz / np.where(present, f, 1.0)),
            -np.inf,
        )
    delta = np.concatenate((unvoiced[:, None], voiced), axis=1)
    freq = np.concatenate((np.zeros((f.shape[0], 1)), f), axis=1)
    return delta, freq


def transition_costs(freq_prev: np.ndarray, freq_cur: np.ndarray, config: ProsodyConfig) -> np.ndarray:
    """Cost of going from each state of the previous frame to each of the current one (eq. 27).

    freq_prev, freq_cur: (..., K) state frequencies (0 = unvoiced); returns (..., K, K).
    """
    correction = 0.01 / config.time_step_s
    jump = config.octave_jump_cost * correction
    vuv = config.voiced_unvoiced_cost * correction
    f1 = freq_prev[..., :, None]
    f2 = freq_cur[..., None, :]
    v1 = f1 > 0
    v2 = f2 > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        octave = np.abs(np.log2(np.where(v1, f1, 1.0) / np.where(v2, f2, 1.0)))
    return np.where(v1 & v2, jump * octave, np.where(v1 == v2, 0.0, vuv))


def viterbi_path(delta: np.ndarray, freq: np.ndarray, config: ProsodyConfig) -> np.ndarray:
    """Best path over a whole signal (Praat's Pitch_pathFinder); returns F0 per frame, NaN where unvoiced."""
    n, k = delta.shape
    if n == 0:
        return np.zeros(0)
    present = np.isfinite(delta)
    used = int(np.max(np.where(present, np.arange(k) + 1, 1)))
    # candidates are stored strongest-first, so unused trailing slots can be dropped for speed
    delta = delta[:, :used]
    freq = freq[:, :used]
    trans = transition_costs(freq[:-1], freq[1:], config)
    back = np.zeros((n, used), dtype=np.int64)
    score = delta[0].copy()
    cols = np.arange(used)
    for t in range(1, n):
        total = score[:, None] - trans[t - 1]
        best = np.argmax(total, axis=0)
        back[t] = best
        score = total[best, cols] + delta[t]
        score -= score[0] if np.isfinite(score[0]) else 0.0
    state = int(np.argmax(score))
    path = np.empty(n, dtype=np.int64)
    for t in range(n - 1, -1, -1):
        path[t] = state
        state = int(back[t, state])
    f0 = freq[np.arange(n), path]
    return np.where(f0 > 0, f0, np.nan)


class FixedLagViterbi:
    """Online Viterbi: frame t is decided when frame t + lag has arrived, by backtracking from the best
    current state (fixed-lag decision; with lag >= a few frames it almost always equals the full path)."""

    def __init__(self, config: ProsodyConfig, lag_frames: int) -> None:
        self.config = config
        self.lag_frames = int(lag_frames)
        self.reset()

    def reset(self) -> None:
        self._score: np.ndarray | None = None
        self._freq_prev: np.ndarray | None = None
        self._back: deque[np.ndarray] = deque()
        self._freqs: deque[np.ndarray] = deque()

    def push(self, delta: np.ndarray, freq: np.ndarray) -> np.ndarray:
        """Add frames (n, K); return F0 (NaN unvoiced) of the frames decided by them, oldest first."""
        decided: list[float] = []
        k = delta.shape[1] if delta.ndim == 2 else 0
        cols = np.arange(k)
        for t in range(delta.shape[0]):
            if self._score is None or self._freq_prev is None:
                self._score = delta[t].copy()
                self._back.append(np.zeros(k, dtype=np.int64))
            else:
                total = self._score[:, None] - transition_costs(self._freq_prev, freq[t], self.config)
                best = np.argmax(total, axis=0)
                self._score = total[best, cols] + delta[t]
                self._score -= self._score[0]
                self._back.append(best)
            self._freq_prev = freq[t]
            self._freqs.append(freq[t])
            if len(self._freqs) > self.lag_frames:
                decided.append(self._decide_oldest())
        return np.asarray(decided, dtype=np.float64)

    def _decide_oldest(self) -> float:
        assert self._score is not None
        state = int(np.argmax(self._score))
        for t in range(len(self._back) - 1, 0, -1):
            state = int(self._back[t][state])
        f = float(self._freqs[0][state])
        self._back.popleft()
        self._freqs.popleft()
        return f if f > 0 else math.nan

    def flush(self) -> np.ndarray:
        """Decide all remaining frames along the best path (end of stream)."""
        if self._score is None or not self._freqs:
            return np.zeros(0)
        state = int(np.argmax(self._score))
        states = [state]
        for t in range(len(self._back) - 1, 0, -1):
            state = int(self._back[t][state])
            states.append(state)
        states.reverse()
        out = [float(fr[s]) for fr, s in zip(self._freqs, states, strict=True)]
        self._back.clear()
        self._freqs.clear()
        return np.array([f if f > 0 else math.nan for f in out], dtype=np.float64)
