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
import scipy.fft

from prosody_audio.config import ProsodyConfig

PERIODS_PER_WINDOW = 3.0  # Praat's value for "To Pitch (ac)" without "very accurate"
INTERPOLATION_DEPTH = 0.5  # fraction of the window over which lags are examined (Praat, AC_HANNING)
SINC_DEPTH = 8  # half-width (in lags) of the windowed-sinc interpolation of r_x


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
        # any FFT length >= window + max lag avoids circular wrap-around; Praat uses a power of two
        nfft = scipy.fft.next_fast_len(self.window_length + self.max_lag_r + 1, real=True)
        while nfft % 2:  # the DCT-I shortcut below needs an even length
            nfft = scipy.fft.next_fast_len(nfft + 1, real=True)
        self.nfft = nfft
        j = np.arange(1, self.window_length + 1, dtype=np.float64)
        self.window = 0.5 - 0.5 * np.cos(2.0 * np.pi * j / (self.window_length + 1))
        spectrum = np.fft.rfft(self.window, self.nfft)
        window_r = np.fft.irfft(spectrum.real**2 + spectrum.imag**2, self.nfft)[: self.max_lag_r + 1]
        self.window_r = window_r / window_r[0]
        self.window32 = self.window.astype(np.float32)
        self.window_r32 = self.window_r.astype(np.float32)
        offsets = np.arange(-SINC_DEPTH + 1, SINC_DEPTH + 1)
        self._sinc_offsets = offsets
        self._sinc_sign = np.where(offsets % 2 == 0, 1.0, -1.0)  # sin(pi (phase - o)) = (-1)^o sin(pi phase)
        a = np.pi / (SINC_DEPTH + 0.5)
        self._sinc_a = a
        self._win_cos = np.cos(a * offsets)
        self._win_sin = np.sin(a * offsets)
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
        Frames are returned in single precision (all later steps run in float32 for speed).
        """
        views = np.lib.stride_tricks.sliding_window_view(samples.astype(np.float32, copy=False), self.window_length)
        frames = views[centres + 1 - self.half_window]
        if self.period <= self.half_window:  # the mean's span lies inside the window: sum the frame
            span = frames[:, self.half_window - self.period : self.half_window + self.period]
            local_mean = span.sum(axis=1, dtype=np.float64) / (2 * self.period)
        else:
            csum = np.concatenate(([0.0], np.cumsum(samples, dtype=np.float64)))
            local_mean = (csum[centres + 1 + self.period] - csum[centres + 1 - self.period]) / (2 * self.period)
        return frames, local_mean

    def candidates(self, frames: np.ndarray, local_mean: np.ndarray, global_peak: float) -> PitchCandidates:
        """Boersma steps 1-3 for a batch of raw frames (n, window_length)."""
        n = frames.shape[0]
        slots = self.n_slots
        # window into a zero-padded FFT buffer in one pass
        padded = np.zeros((n, self.nfft), dtype=np.float32)
        windowed = padded[:, : self.window_length]
        np.multiply(frames - local_mean[:, None].astype(np.float32), self.window32, out=windowed)
        local_peak = np.abs(windowed[:, self._peak_slice]).max(axis=1) if n else np.zeros(0)
        if global_peak > 0:
            relative_peak = np.minimum(local_peak / global_peak, 1.0)
        else:
            relative_peak = np.zeros(n)
        freq = np.zeros((n, slots))
        strength = np.zeros((n, slots))
        if n == 0:
            return PitchCandidates(freq, strength, relative_peak)
        # single precision: r_x needs ~1e-4 relative accuracy, float32 FFTs give ~1e-6 at twice the speed
        spectrum = scipy.fft.rfft(padded, axis=1, overwrite_x=True)
        power = spectrum.real**2 + spectrum.imag**2
        # the power spectrum is real and even, so its inverse FFT is a DCT-I (half the work of irfft)
        ac = scipy.fft.dct(power, type=1, axis=1, overwrite_x=True)[:, : self.max_lag_r + 1]
        energy = ac[:, :1]
        silent = (energy[:, 0] <= 0.0) | (local_peak == 0.0)
        r = ac / (np.where(energy > 0, energy, 1.0) * self.window_r32)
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
        y0 = r[rows, lag_i - 1].astype(np.float64)
        y1 = r[rows, lag_i].astype(np.float64)
        y2 = r[rows, lag_i + 1].astype(np.float64)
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
        rows, f, refined_strength = rows[ok], f[ok], refined_strength[ok]
        rank = np.arange(rows.size) - np.searchsorted(rows, rows, side="left")  # voiced slots stay a prefix
        freq[rows, rank] = f
        strength[rows, rank] = refined_strength
        return PitchCandidates(freq, strength, relative_peak)

    def _sinc_interpolate(self, r: np.ndarray, rows: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Windowed-sinc interpolation of r_x (symmetric in the lag) at fractional lags x (Praat's
        NUM_interpolate_sinc: sinc(d) * (1 + cos(pi d / (depth + 1/2))) / 2 over 2 * depth lags)."""
        base = np.floor(x).astype(np.int64)
        phase = np.maximum(x - base, 1e-9)  # d = phase - offset is never 0
        idx = base[:, None] + self._sinc_offsets[None, :]
        d = phase[:, None] - self._sinc_offsets[None, :]
        sinc = (np.sin(np.pi * phase)[:, None] * self._sinc_sign) / (np.pi * d)
        # cos(a (phase - o)) = cos(a phase) cos(a o) + sin(a phase) sin(a o)
        ap = self._sinc_a * phase
        window = 0.5 + 0.5 * (np.cos(ap)[:, None] * self._win_cos + np.sin(ap)[:, None] * self._win_sin)
        idx_c = np.abs(idx)
        weights = sinc * window
        weights[idx_c > self.max_lag_r] = 0.0
        values = r[rows[:, None], np.minimum(idx_c, self.max_lag_r)]
        return np.einsum("ij,ij->i", values, weights)

    def _refine(self, r: np.ndarray, rows: np.ndarray, lag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Improve the parabolic maximum: a parabola through three sinc-interpolated points around it
        (Praat maximises the sinc interpolation with Brent's method; one parabola step is within 1e-3 lag)."""
        h = 0.25
        xs = np.concatenate((lag - h, lag, lag + h))
        ys = self._sinc_interpolate(r, np.tile(rows, 3), xs).reshape(3, -1)
        dr = 0.5 * (ys[2] - ys[0])
        d2r = 2.0 * ys[1] - ys[0] - ys[2]
        ok = d2r > 0
        safe = np.where(ok, d2r, 1.0)
        step = np.where(ok, np.clip(dr / safe, -1.0, 1.0), 0.0)
        return lag + h * step, ys[1] + np.where(ok, 0.5 * dr * dr / safe, 0.0)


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


class PathCosts:
    """One Viterbi step of Praat's Pitch_pathFinder (eq. 27), for lists of states (state 0 = unvoiced).

    Most frames have only a few candidates, where plain Python beats numpy's per-call overhead; larger
    frames use numpy.  Both give the same result.
    """

    SMALL = 36  # states(prev) * states(cur) up to which the pure-Python step is used

    def __init__(self, config: ProsodyConfig) -> None:
        correction = 0.01 / config.time_step_s  # Praat scales the costs to a 10 ms time step
        self.jump = config.octave_jump_cost * correction
        self.vuv = config.voiced_unvoiced_cost * correction

    def step(self, score: list[float], log_prev: list[float], delta_cur: list[float], log_cur: list[float]
             ) -> tuple[list[float], list[int]]:
        """New scores of the current states and the best previous state of each."""
        kp, kc = len(score), len(delta_cur)
        if kc == 1 and kp == 1:  # silence: nothing to choose
            return [score[0] + delta_cur[0]], [0]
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


class FixedLagViterbi:
    """Online Viterbi: frame t is decided when frame t + lag has arrived, by backtracking from the best
    current state (fixed-lag decision; with lag >= a few frames it almost always equals the full path)."""

    def __init__(self, config: ProsodyConfig, lag_frames: int) -> None:
        self.config = config
        self.lag_frames = int(lag_frames)
        self._costs = PathCosts(config)
        self.reset()

    def reset(self) -> None:
        self._score: list[float] = []
        self._log_prev: list[float] = []
        self._back: deque[list[int]] = deque()
        self._freqs: deque[list[float]] = deque()

    def push(self, delta: np.ndarray, freq: np.ndarray) -> np.ndarray:
        """Add frames (n, K); return F0 (NaN unvoiced) of the frames decided by them, oldest first."""
        decided: list[float] = []
        deltas, logs = state_lists(delta, freq)
        freq_rows = freq.tolist()
        for t in range(len(deltas)):
            if not self._score:
                self._score = deltas[t]
                self._back.append([0] * len(self._score))
            else:
                self._score, b = self._costs.step(self._score, self._log_prev, deltas[t], logs[t])
                top = max(self._score)
                self._score = [v - top for v in self._score]  # keep the numbers small on endless streams
                self._back.append(b)
            self._log_prev = logs[t]
            self._freqs.append(freq_rows[t][: len(deltas[t])])
            if len(self._freqs) > self.lag_frames:
                decided.append(self._decide_oldest())
        return np.asarray(decided, dtype=np.float64)

    def _best_states(self) -> list[int]:
        """Best path through the undecided frames, oldest first."""
        state = max(range(len(self._score)), key=self._score.__getitem__)
        states = [state]
        for t in range(len(self._back) - 1, 0, -1):
            state = self._back[t][state]
            states.append(state)
        states.reverse()
        return states

    def _decide_oldest(self) -> float:
        state = self._best_states()[0]
        f = self._freqs[0][state]
        self._back.popleft()
        self._freqs.popleft()
        return f if f > 0 else math.nan

    def flush(self) -> np.ndarray:
        """Decide all remaining frames along the best path (end of stream)."""
        if not self._score or not self._freqs:
            return np.zeros(0)
        out = [fr[s] for fr, s in zip(self._freqs, self._best_states(), strict=True)]
        self._back.clear()
        self._freqs.clear()
        return np.array([f if f > 0 else math.nan for f in out], dtype=np.float64)
