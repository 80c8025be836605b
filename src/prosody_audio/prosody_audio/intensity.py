"""Intensity I in dB: the squared signal smoothed by a Gaussian-like analysis window (Levine 2009, section 4.1).

As Praat's "To Intensity" (Sound_to_Intensity.cpp): the window is a Kaiser-Bessel approximation of a
Gaussian with physical duration 6.4 / floor (effective duration 3.2 / floor), i.e. 85 ms at 75 Hz:
    w(x) = I0((2 pi^2 + 0.5) sqrt(1 - x^2)),  x in [-1, 1] over the half window.
Per frame, the (unweighted) mean of the samples under the window is subtracted first when
`subtract_mean` is set (Praat's default: it removes DC and very low frequencies), then
    I = 10 log10( sum(w (x - mean)^2) / sum(w) / (2e-5)^2 )      [dB re 20 uPa, samples taken as Pa]
and frames with a power below 1e-30 get -300 dB, as in Praat.  At the ends of the signal the window is
clipped to the available samples (Praat does the same).

`intensity_window_fraction` < 1 keeps only the central part |x| <= fraction of the window: at the default
0.7 the dropped tails hold 0.06 % of the window's weight (edge weight 0.4 % of the centre) and the online
look-ahead shrinks from 43 to 30 ms at 75 Hz, no longer than the pitch's (20 ms window + usually one frame
of path decision); bench/prosody_accuracy.py prints the resulting difference to Praat.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from prosody_audio.compiled import kernels as _kernels
from prosody_audio.config import ProsodyConfig

REFERENCE_PRESSURE_SQUARED = 4e-10  # (2e-5 Pa)^2
SILENT_DB = -300.0  # Praat's value for a frame with no power


@functools.cache
def _kaiser_window(sample_rate: int, floor_hz: float, fraction: float) -> np.ndarray:
    """The window of the module docstring, shared by every analysis at this rate and floor (np.i0 over it
    costs about a millisecond)."""
    half_duration = 3.2 / floor_hz
    # optionally drop the far tails (weights below 0.4 % of the centre at 0.7): less look-ahead online
    half_window = math.floor(fraction * half_duration * sample_rate)
    x = np.arange(-half_window, half_window + 1, dtype=np.float64) / (half_duration * sample_rate)
    root = 1.0 - x * x
    window = np.where(root > 0, np.i0((2 * np.pi**2 + 0.5) * np.sqrt(np.maximum(root, 0.0))), 0.0)
    window.setflags(write=False)
    return window


class GaussianIntensity:
    """Intensity frames for one sample rate; window as in Praat."""

    def __init__(self, sample_rate: int, config: ProsodyConfig) -> None:
        self.sample_rate = int(sample_rate)
        self.subtract_mean = config.subtract_mean
        self.window = _kaiser_window(self.sample_rate, config.intensity_floor_hz, config.intensity_window_fraction)
        self.half_window = (self.window.size - 1) // 2
        self.window_sum = float(self.window.sum())
        self._box = np.ones(self.window.size)
        self._window_cumsum = np.cumsum(self.window)  # weights of a window's first samples (partial_floor_db)
        self.reach = self.half_window

    def frames_db(self, samples: np.ndarray, centres: np.ndarray, valid_lo: int, valid_hi: int) -> np.ndarray:
        """Intensity (dB) of frames centred at `centres` (indices into `samples`).

        Only samples[valid_lo:valid_hi] exist; windows reaching outside are clipped to that range.
        """
        centres = np.ascontiguousarray(centres, dtype=np.int64)
        out = np.empty(centres.size)
        if _kernels is not None and self._compiled(samples):  # one pass per window, clipped ones too
            _kernels.window_levels(samples, centres, self.window, 0.0, self.subtract_mean, valid_lo, valid_hi, out)
            return out
        h = self.half_window
        inner = (centres - h >= valid_lo) & (centres + h < valid_hi)
        if np.any(inner):
            starts = centres[inner] - h
            weighted_sq = self._weighted_sums(samples * samples, starts, self.window)
            if self.subtract_mean:
                # sum w (x - m)^2 = sum w x^2 - 2 m sum w x + m^2 sum w, with m the plain window mean
                mean = self._weighted_sums(samples, starts, self._box) / self._box.size
                weighted = self._weighted_sums(samples, starts, self.window)
                power_sum = weighted_sq - 2.0 * mean * weighted + mean * mean * self.window_sum
            else:
                power_sum = weighted_sq
            out[inner] = self._to_db(power_sum / self.window_sum)
        for j in np.nonzero(~inner)[0]:
            c = int(centres[j])
            lo = max(valid_lo, c - h)
            hi = min(valid_hi, c + h + 1)
            if hi <= lo:
                out[j] = SILENT_DB
                continue
            seg = samples[lo:hi]
            w = self.window[lo - (c - h) : hi - (c - h)]
            if self.subtract_mean:
                seg = seg - seg.mean()
            out[j] = self._to_db(np.array([float(np.dot(seg * seg, w) / w.sum())]))[0]
        return out

    def frames_and_emphasized_db(self, samples: np.ndarray, centres: np.ndarray, valid_lo: int, valid_hi: int,
                                 nucleus: GaussianIntensity, coefficient: float) -> tuple[np.ndarray, np.ndarray]:
        """(`frames_db`, `nucleus.emphasized_db`) of the same frames; with the compiled kernels from one pass
        over each window when `nucleus` has this window and subtracts no mean (the offline batches)."""
        centres = np.ascontiguousarray(centres, dtype=np.int64)
        if (_kernels is not None and self._compiled(samples) and nucleus.window is self.window
                and not nucleus.subtract_mean and centres.size > 1):
            levels, emphasized = np.empty(centres.size), np.empty(centres.size)
            _kernels.window_levels(samples, centres, self.window, 0.0, self.subtract_mean, valid_lo, valid_hi,
                                   levels, coefficient, emphasized)
            return levels, emphasized
        return (self.frames_db(samples, centres, valid_lo, valid_hi),
                nucleus.emphasized_db(samples, centres, valid_lo, valid_hi, coefficient))

    def frame_db(self, samples: np.ndarray, centre: int, valid_lo: int, valid_hi: int) -> float:
        """`frames_db` for one frame (online hot path)."""
        h = self.half_window
        if centre - h < valid_lo or centre + h >= valid_hi:
            return float(self.frames_db(samples, np.array([centre]), valid_lo, valid_hi)[0])
        if _kernels is not None and samples.dtype == np.float64 and samples.flags.c_contiguous:
            power, total, weighted = _kernels.window_sums(samples, centre - h, self.window, 0.0)
        else:
            seg = samples[centre - h : centre + h + 1]
            power = float(np.dot(seg * seg, self.window))
            total = float(np.add.reduce(seg))
            weighted = float(np.dot(seg, self.window))
        return self._power_db(power, total, weighted)

    def _power_db(self, power: float, total: float, weighted: float) -> float:
        """dB of one full window from its sums: sum w x^2, sum x, sum w x."""
        if self.subtract_mean:
            mean = total / self.window.size
            power += -2.0 * mean * weighted + mean * mean * self.window_sum
        level = max(power, 0.0) / self.window_sum / REFERENCE_PRESSURE_SQUARED
        return SILENT_DB if level < 1e-30 else 10.0 * math.log10(level)

    def partial_floor_db(self, samples: np.ndarray, centre: int, available: int, coefficient: float | None = None
                         ) -> float:
        """A lower bound of `frame_db` (coefficient None) or of `emphasized_db` (pre-emphasis coefficient) of
        the frame centred at `centre` from samples[centre - half_window : available] only, the start of its
        window (the rest not pushed yet; the window must not be clipped at the signal start).

        The weighted sum of squares over part of the window is at most the whole one; with the window mean
        subtracted, the partial sum is at least its minimum over all possible means.  A relative margin of
        1e-9 keeps the bound below the final value whatever the rounding.
        """
        h = self.half_window
        lo = centre - h
        hi = min(available, centre + h + 1)
        if hi <= lo:
            return SILENT_DB
        if _kernels is not None and lo >= 1 and self._compiled(samples):  # the sums in one compiled pass
            power, _, weighted = _kernels.window_sums(samples, lo, self.window[: hi - lo],
                                                      0.0 if coefficient is None else coefficient)
        else:
            if coefficient is None:
                seg = samples[lo:hi]
            else:
                part = samples[lo - 1 : hi]
                seg = part[1:] - coefficient * part[:-1]
            w = self.window[: hi - lo]
            power = float(np.dot(seg * seg, w))
            weighted = float(np.dot(seg, w))
        if coefficient is None and self.subtract_mean:
            power -= weighted * weighted / float(self._window_cumsum[hi - lo - 1])
        level = max(power, 0.0) * (1.0 - 1e-9) / self.window_sum / REFERENCE_PRESSURE_SQUARED
        return SILENT_DB if level < 1e-30 else 10.0 * math.log10(level)

    def emphasized_db(self, samples: np.ndarray, centres: np.ndarray, valid_lo: int, valid_hi: int,
                      coefficient: float) -> np.ndarray:
        """`frames_db` of the pre-emphasised signal y[n] = x[n] - coefficient * x[n-1] (the nucleus curve of
        the syllable segmentation, syllables.py): the first-order high-pass tilts the spectrum by up to
        6 dB/octave, so the low murmur of nasals and voiced consonants weighs less against the formants of
        vowels and the dips between syllables come out deeper.  samples[valid_lo - 1] is the sample before
        the first valid one (a zero of the padding at the start of a signal)."""
        centres = np.asarray(centres, dtype=np.int64)
        h = self.half_window
        if centres.size == 1:
            return np.array([self.emphasized_frame_db(samples, int(centres[0]), valid_lo, valid_hi, coefficient)])
        if _kernels is not None and self._compiled(samples):  # one pass per window, filtering on the fly
            out = np.empty(centres.size)
            _kernels.window_levels(samples, np.ascontiguousarray(centres), self.window, coefficient,
                                   self.subtract_mean, valid_lo, valid_hi, out)
            return out
        lo = max(int(centres.min()) - h, valid_lo, 1)
        hi = min(int(centres.max()) + h + 1, valid_hi)
        part = samples[lo - 1 : hi]
        emphasized = part[1:] - coefficient * part[:-1]
        return self.frames_db(emphasized, centres - lo, valid_lo - lo, valid_hi - lo)

    def emphasized_frame_db(self, samples: np.ndarray, centre: int, valid_lo: int, valid_hi: int,
                            coefficient: float) -> float:
        """`emphasized_db` for one frame (online hot path)."""
        h = self.half_window
        if (_kernels is not None and centre - h >= max(valid_lo, 1) and centre + h < valid_hi
                and samples.dtype == np.float64 and samples.flags.c_contiguous):
            return self._power_db(*_kernels.window_sums(samples, centre - h, self.window, coefficient))
        lo = max(centre - h, valid_lo, 1)
        hi = min(centre + h + 1, valid_hi)
        part = samples[lo - 1 : hi]
        emphasized = part[1:] - coefficient * part[:-1]
        return self.frame_db(emphasized, centre - lo, valid_lo - lo, valid_hi - lo)

    @staticmethod
    def _compiled(samples: np.ndarray) -> bool:
        """Whether the compiled kernels (_kernels.c, when built) take these samples (else the numpy path)."""
        return samples.dtype == np.float64 and samples.flags.c_contiguous

    def _weighted_sums(self, values: np.ndarray, starts: np.ndarray, kernel: np.ndarray) -> np.ndarray:
        """sum_j kernel[j] * values[start + j] for each start.

        Evenly spaced starts (the usual case) are done in blocks of one hop: the signal is cut into rows of
        `hop` samples, multiplied once by the window cut the same way, and frame k sums the diagonal
        M[k + b, b] -- about (window / hop) times fewer multiplications than one dot product per frame.
        """
        length = kernel.size
        if starts.size > 2:
            hop = int(starts[1] - starts[0])
            even = hop > 0 and bool(np.all(np.diff(starts) == hop))
        else:
            even = False
        if not even:
            views = np.lib.stride_tricks.sliding_window_view(values, length)
            return np.asarray(views[starts] @ kernel)
        n_blocks = -(-length // hop)
        blocks = np.zeros(n_blocks * hop)
        blocks[:length] = kernel
        rows = starts.size + n_blocks - 1
        first = int(starts[0])
        seg = values[first : first + rows * hop]
        if seg.size < rows * hop:  # the last rows may run past the end: those samples get weight 0
            seg = np.concatenate((seg, np.zeros(rows * hop - seg.size)))
        products = seg.reshape(rows, hop) @ blocks.reshape(n_blocks, hop).T
        total = np.zeros(starts.size)
        for b in range(n_blocks):
            total += products[b : b + starts.size, b]
        return total

    @staticmethod
    def _to_db(power: np.ndarray) -> np.ndarray:
        intensity = np.maximum(power, 0.0) / REFERENCE_PRESSURE_SQUARED
        with np.errstate(divide="ignore"):
            return np.where(intensity < 1e-30, SILENT_DB, 10.0 * np.log10(np.maximum(intensity, 1e-300)))
