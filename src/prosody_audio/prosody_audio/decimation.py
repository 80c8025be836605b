"""Low-pass filtering and integer decimation of the signal the pitch candidates are searched on.

The autocorrelation search (pitch.py) needs the band up to a few kHz only: F0 <= pitch_ceiling_hz and the
first formants carry the periodicity.  Above `PITCH_SEARCH_RATE_HZ` the signal is filtered and kept every
D-th sample, D = floor(rate / PITCH_SEARCH_RATE_HZ), so the frames' windows and FFTs are D times shorter
(at 48 kHz: 6x).  The filter is a Hann-windowed sinc with its cut-off at `PASSBAND_FRACTION` of the new
Nyquist frequency and `ZERO_CROSSINGS` zero crossings of the decimated rate on each side.  Offline and
online decimate the same way (decimated sample m lies at input sample m * D), so both search the same
samples.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from prosody_audio.compiled import kernels as _kernels

PITCH_SEARCH_RATE_HZ = 8000.0  # lowest rate the search runs at after decimation
# cut-off / new Nyquist frequency: at 0.9 a syllable count of espeak's en+f3 voice changed (one frame's
# voicing), at 0.95 none on the project's benchmarks (bench/prosody_syllables.py)
PASSBAND_FRACTION = 0.95
SMALL_COUNT = 512  # outputs up to which decimate_at filters every input position and keeps every D-th
ZERO_CROSSINGS = 4  # half-length of the filter, in samples of the decimated signal (see SearchGrid)


def decimation_factor(sample_rate: float, pitch_ceiling_hz: float) -> int:
    """D >= 1 for this rate: the largest D that keeps the search rate >= PITCH_SEARCH_RATE_HZ and >= 12 times
    the ceiling (lags of at least 12 samples, about as at 8 kHz with the default 600 Hz ceiling, so the parabolic lag
    interpolation is as accurate as on an 8 kHz recording)."""
    lowest = max(PITCH_SEARCH_RATE_HZ, 12.0 * pitch_ceiling_hz)
    return max(1, math.floor(sample_rate / lowest))


@functools.cache
def lowpass_taps(factor: int) -> np.ndarray:
    """Filter taps (length 2 * ZERO_CROSSINGS * factor + 1, sum 1) for decimation by `factor`."""
    half = ZERO_CROSSINGS * factor
    n = np.arange(-half, half + 1, dtype=np.float64)
    cutoff = PASSBAND_FRACTION / factor  # in units of the input Nyquist frequency
    taps = cutoff * np.sinc(cutoff * n) * (0.5 + 0.5 * np.cos(np.pi * n / (half + 1)))
    taps /= taps.sum()
    taps.setflags(write=False)
    return taps


@functools.cache
def _polyphase_taps(factor: int) -> np.ndarray:
    """The taps zero-padded to a multiple of `factor` and cut into rows of `factor` (Q, factor)."""
    taps = lowpass_taps(factor)
    rows = -(-taps.size // factor)
    padded = np.zeros(rows * factor)
    padded[: taps.size] = taps
    padded.setflags(write=False)
    return padded.reshape(rows, factor)


def decimate_at(samples: np.ndarray, first: int, count: int, factor: int) -> np.ndarray:
    """Filtered samples at input positions first, first + factor, ... (count of them).

    samples must extend ZERO_CROSSINGS * factor samples on each side of those positions.  Polyphase: the
    input cut into rows of `factor` samples, output m = sum_q row[m + q] . taps[q] (Q matrix-vector products
    over contiguous rows instead of one dot product per output); with the compiled kernels one dot product
    per output in C, which computes the same up to rounding (test_kernels.py)."""
    taps = lowpass_taps(factor)
    half = (taps.size - 1) // 2
    start = first - half
    if start < 0 or count < 1 or start + (count - 1) * factor + taps.size > samples.size:
        raise ValueError(f"decimate_at: positions {first}..{first + (count - 1) * factor} need {half} samples "
                         f"on each side of {samples.size} samples")
    if _kernels is not None and samples.dtype == np.float64 and samples.flags.c_contiguous:
        out = np.empty(count)  # the taps at the kept positions only, in one pass (_kernels.c)
        _kernels.decimate(samples, first, count, factor, taps, out)
        return out
    if count <= SMALL_COUNT:  # online, a push's worth: one C call beats Q matrix products' per-call costs
        stop = start + (count - 1) * factor + taps.size
        return np.correlate(samples[start:stop], taps, mode="valid")[::factor]  # the taps are symmetric
    phases = _polyphase_taps(factor)
    rows = count - 1 + phases.shape[0]
    seg = samples[start : start + rows * factor]
    if seg.size < rows * factor:  # the padding taps (weight 0) may run past the end
        seg = np.concatenate((seg, np.zeros(rows * factor - seg.size)))
    blocks = seg.reshape(rows, factor)
    out = blocks[:count] @ phases[0]
    for q in range(1, phases.shape[0]):
        out += blocks[q : q + count] @ phases[q]
    return out


class SearchGrid:
    """Where the frames' pitch windows lie on the decimated signal (decimated sample m = input sample m * D).

    A frame centred at input sample c is analysed around decimated sample
        k(c) = floor((c + full_reach - filter_half) / D) - search_reach,
    the latest one whose window (search_reach decimated samples after k) and filter (filter_half input samples
    after that) end within the samples the full-rate window would need (full_reach after c): the stream waits
    for no more audio than without decimation.  The window's centre lies about filter_half input samples
    (1.25 ms at the default settings) before c; offline and online use the same k.
    """

    def __init__(self, factor: int, full_reach: int, search_reach: int) -> None:
        self.factor = int(factor)
        self.full_reach = int(full_reach)
        self.search_reach = int(search_reach)
        self.filter_half = (lowpass_taps(self.factor).size - 1) // 2 if self.factor > 1 else 0
        # input samples before a centre that its decimated window and filter may reach (generous)
        self.reach_before = self.full_reach + 2 * self.filter_half + 3 * self.factor

    def search_index(self, centre: int) -> int:
        """k(c) of the class docstring for one input sample index."""
        return (centre + self.full_reach - self.filter_half) // self.factor - self.search_reach

    def search_indices(self, centres: np.ndarray) -> np.ndarray:
        """`search_index` of an array of input sample indices."""
        return (centres + self.full_reach - self.filter_half) // self.factor - self.search_reach
