"""Audio input for the prosody analysis: files (WAV/FLAC) and raw PCM bytes from a topic.

Everything the analysis receives is mono float64 in [-1, 1] at the source's own sample rate; the
analysis (report chapter 4: pitch by autocorrelation, intensity from the squared signal) works at any
rate, so nothing is resampled here.

Documented handling of bad input (issue 3, "Bad input"):

- missing file, unreadable/unknown format (e.g. a text file renamed ``.wav``), truncated or corrupt
  header, zero samples, sample rate outside ``[MIN_SAMPLE_RATE, MAX_SAMPLE_RATE]``:
  :class:`AudioFormatError` naming the file and the problem;
- a file truncated inside its data chunk: libsndfile reads the samples that are there (the header's
  frame count is not trusted), the file loads shorter;
- stereo / multichannel: mixed down to mono by the mean of the channels (a channel that is silent
  lowers the level by ``20*log10(channels)`` dB; intensity is normalised per speaker/channel later);
- NaN / inf samples (float files and float PCM only): replaced by 0 and counted;
- DC offset: the intensity of section 4.1 is the Gaussian-smoothed *squared* signal, so a constant
  offset ``c`` adds ``c**2`` to every frame and would lift silence above the silence threshold.
  Files: the mean is subtracted (the offset removed is reported). Live streams (microphone, topic):
  :class:`DcBlocker`, a causal first-order high-pass at ``DEFAULT_DC_CUTOFF_HZ``;
- clipping: samples at or above ``CLIP_LEVEL`` of full scale are counted and reported as a fraction;
  the audio is analysed anyway (clipping flattens peaks but keeps the syllable rhythm);
- silence and pure noise load normally (the analysis decides there is no voiced speech).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf
from scipy.signal import lfilter

_LOG = logging.getLogger(__name__)

MIN_SAMPLE_RATE = 8000
MAX_SAMPLE_RATE = 48000
# |x| at or above this fraction of full scale counts as clipped (an unsigned 8-bit full-scale sample
# is 127/128 = 0.992, so the level must sit below that).
CLIP_LEVEL = 0.99
DEFAULT_DC_CUTOFF_HZ = 10.0
# A removed mean is reported from this size on (-46 dBFS); below it is noise in the mean estimate.
DC_REPORT_LEVEL = 0.005

# GStreamer raw-audio format names (as in audio_common's AudioInfo.sample_format) -> numpy dtype and
# the scale that maps the integer range to [-1, 1). S24LE is packed 3 bytes per sample.
_PCM_FORMATS: dict[str, tuple[str, int]] = {
    "S8": ("i1", 1),
    "U8": ("u1", 1),
    "S16LE": ("<i2", 2),
    "S24LE": ("s24", 3),
    "S32LE": ("<i4", 4),
    "F32LE": ("<f4", 4),
    "F64LE": ("<f8", 8),
}
PCM_FORMATS: tuple[str, ...] = tuple(_PCM_FORMATS)


class AudioFormatError(ValueError):
    """Audio that cannot be analysed: the message names the source and the problem."""


@dataclass(frozen=True)
class SampleQuality:
    """What :func:`sanitize_samples` found and fixed in a block of samples."""

    n_samples: int
    n_nonfinite: int  # NaN/inf samples replaced by 0
    n_clipped: int  # samples with |x| >= CLIP_LEVEL
    dc_offset: float  # mean removed (0.0 when DC removal was not requested)

    @property
    def clipped_fraction(self) -> float:
        return self.n_clipped / self.n_samples if self.n_samples else 0.0

    def problems(self) -> list[str]:
        """Human-readable findings, empty when the block is clean."""
        found = []
        if self.n_nonfinite:
            found.append(f"{self.n_nonfinite} NaN/inf samples replaced by 0")
        if self.n_clipped:
            found.append(f"{100.0 * self.clipped_fraction:.2f}% of samples clipped (|x| >= {CLIP_LEVEL})")
        if abs(self.dc_offset) >= DC_REPORT_LEVEL:
            found.append(f"DC offset {self.dc_offset:+.4f} of full scale removed")
        return found


@dataclass(frozen=True)
class LoadedAudio:
    """A decoded file: mono float64 samples in [-1, 1], its rate, and what was fixed on loading."""

    samples: np.ndarray
    sample_rate: int
    source_channels: int
    subtype: str  # libsndfile subtype, e.g. "PCM_16", "FLOAT"
    quality: SampleQuality

    @property
    def duration_s(self) -> float:
        return self.samples.size / self.sample_rate


def sanitize_samples(samples: np.ndarray, remove_dc: bool = False) -> tuple[np.ndarray, SampleQuality]:
    """Return a finite float64 copy of ``samples`` (NaN/inf -> 0), optionally mean-free, and what was found.

    Clipping is counted before the DC removal, on the values as they came from the converter.
    """
    clean = np.array(samples, dtype=np.float64, copy=True)
    finite = np.isfinite(clean)
    n_nonfinite = int(clean.size - np.count_nonzero(finite))
    if n_nonfinite:
        clean[~finite] = 0.0
    n_clipped = int(np.count_nonzero(np.abs(clean) >= CLIP_LEVEL))
    dc_offset = 0.0
    if remove_dc and clean.size:
        dc_offset = float(clean.mean())
        clean -= dc_offset
    # Float files may exceed full scale; the analysis is specified on [-1, 1].
    np.clip(clean, -1.0, 1.0, out=clean)
    return clean, SampleQuality(clean.size, n_nonfinite, n_clipped, dc_offset)


def read_audio(path: str | Path, remove_dc: bool = True) -> LoadedAudio:
    """Decode a WAV/FLAC (any libsndfile format) file to mono float64, see the module docstring.

    Raises:
        AudioFormatError: the file is missing, not audio, corrupt, empty, or its rate is out of range.
    """
    path = Path(path)
    if not path.exists():
        raise AudioFormatError(f"{path}: no such file")
    if not path.is_file():
        raise AudioFormatError(f"{path}: not a regular file")
    if path.stat().st_size == 0:
        raise AudioFormatError(f"{path}: empty file (0 bytes), not audio")
    try:
        with sf.SoundFile(str(path)) as audio_file:
            sample_rate = int(audio_file.samplerate)
            channels = int(audio_file.channels)
            subtype = str(audio_file.subtype)
            if not MIN_SAMPLE_RATE <= sample_rate <= MAX_SAMPLE_RATE:
                raise AudioFormatError(
                    f"{path}: sample rate {sample_rate} Hz is outside the supported "
                    f"{MIN_SAMPLE_RATE}..{MAX_SAMPLE_RATE} Hz; resample it first "
                    f"(e.g. sox in.wav -r 16000 out.wav)"
                )
            frames = audio_file.read(dtype="float64", always_2d=True)
    except sf.LibsndfileError as error:
        raise AudioFormatError(f"{path}: not a readable audio file ({error.error_string})") from error
    except (RuntimeError, TypeError) as error:  # soundfile raises these for some malformed headers
        raise AudioFormatError(f"{path}: not a readable audio file ({error})") from error
    if frames.shape[0] == 0:
        raise AudioFormatError(f"{path}: contains no audio samples (header only or truncated header)")
    mono = frames.mean(axis=1) if channels > 1 else frames[:, 0]
    samples, quality = sanitize_samples(mono, remove_dc=remove_dc)
    return LoadedAudio(samples, sample_rate, channels, subtype, quality)


def load_audio(path: str | Path, remove_dc: bool = True) -> tuple[np.ndarray, int]:
    """Load ``path`` as mono float64 in [-1, 1] and its sample rate; log a warning for each fix made.

    See :func:`read_audio` for the details and :class:`SampleQuality` for what is reported.
    """
    loaded = read_audio(path, remove_dc=remove_dc)
    for problem in loaded.quality.problems():
        _LOG.warning("%s: %s", path, problem)
    return loaded.samples, loaded.sample_rate


def pcm_frame_size(sample_format: str, channels: int) -> int:
    """Bytes per interleaved frame of ``channels`` samples in GStreamer format ``sample_format``."""
    if sample_format not in _PCM_FORMATS:
        raise AudioFormatError(
            f"unknown sample_format {sample_format!r}; expected one of {', '.join(PCM_FORMATS)}"
        )
    if channels < 1:
        raise AudioFormatError(f"channels must be >= 1, got {channels}")
    return _PCM_FORMATS[sample_format][1] * channels


def decode_pcm(data: bytes, sample_format: str, channels: int) -> np.ndarray:
    """Decode interleaved raw PCM bytes to mono float64 (mean of channels), integers scaled to [-1, 1).

    Float formats are returned as they are (NaN/inf included); pass the result through
    :func:`sanitize_samples` before analysis.

    Raises:
        AudioFormatError: unknown ``sample_format``, ``channels < 1``, or a byte count that is not a
            whole number of frames.
    """
    frame_size = pcm_frame_size(sample_format, channels)
    raw = bytes(data)
    if len(raw) % frame_size:
        raise AudioFormatError(
            f"{len(raw)} bytes of {sample_format} x {channels} channel(s) is not a whole number of "
            f"{frame_size}-byte frames"
        )
    dtype, width = _PCM_FORMATS[sample_format]
    if sample_format == "S24LE":
        packed = np.frombuffer(raw, dtype=np.uint8).reshape(-1, 3).astype(np.int32)
        ints = packed[:, 0] | (packed[:, 1] << 8) | (packed[:, 2] << 16)
        ints = np.where(ints >= 1 << 23, ints - (1 << 24), ints)
        values = ints.astype(np.float64) / float(1 << 23)
    elif sample_format == "U8":
        values = (np.frombuffer(raw, dtype=np.uint8).astype(np.float64) - 128.0) / 128.0
    elif sample_format.startswith("F"):
        values = np.frombuffer(raw, dtype=dtype).astype(np.float64)
    else:
        values = np.frombuffer(raw, dtype=dtype).astype(np.float64) / float(1 << (8 * width - 1))
    if channels > 1:
        values = values.reshape(-1, channels).mean(axis=1)
    return values


def encode_pcm(samples: np.ndarray, sample_format: str, channels: int = 1) -> bytes:
    """Inverse of :func:`decode_pcm` for publishers and tests: float samples -> interleaved PCM bytes.

    ``samples`` is ``(n,)`` (duplicated to every channel) or ``(n, channels)``; values are clipped to
    [-1, 1] for the integer formats.
    """
    pcm_frame_size(sample_format, channels)
    values = np.asarray(samples, dtype=np.float64)
    if values.ndim == 1:
        values = np.repeat(values[:, None], channels, axis=1)
    if values.ndim != 2 or values.shape[1] != channels:
        raise AudioFormatError(f"samples of shape {values.shape} do not match {channels} channel(s)")
    flat = values.reshape(-1)
    dtype, width = _PCM_FORMATS[sample_format]
    if sample_format.startswith("F"):
        return flat.astype(dtype).tobytes()
    full_scale = float(1 << (8 * width - 1))
    ints = np.clip(np.round(np.clip(flat, -1.0, 1.0) * full_scale), -full_scale, full_scale - 1).astype(
        np.int64
    )
    if sample_format == "U8":
        return (ints + 128).astype(np.uint8).tobytes()
    if sample_format == "S24LE":
        unsigned = (ints & 0xFFFFFF).astype(np.uint32)
        packed = np.stack([unsigned & 0xFF, (unsigned >> 8) & 0xFF, (unsigned >> 16) & 0xFF], axis=1)
        return packed.astype(np.uint8).tobytes()
    return ints.astype(dtype).tobytes()


class DcBlocker:
    """Causal DC-removal high-pass for live audio: ``y[n] = x[n] - x[n-1] + r * y[n-1]``.

    ``r = exp(-2*pi*cutoff_hz/sample_rate)``: at the default 10 Hz the filter settles within ~50 ms
    of a DC step and attenuates the 75 Hz pitch floor by < 0.1 dB. State carries over between calls,
    so chunked and whole-signal filtering give the same output.
    """

    def __init__(self, sample_rate: int, cutoff_hz: float = DEFAULT_DC_CUTOFF_HZ) -> None:
        if sample_rate <= 0:
            raise ValueError(f"sample_rate must be > 0, got {sample_rate}")
        if not 0.0 < cutoff_hz < sample_rate / 2:
            raise ValueError(f"cutoff_hz must be in (0, {sample_rate / 2}), got {cutoff_hz}")
        self.sample_rate = sample_rate
        self.cutoff_hz = cutoff_hz
        self.pole = math.exp(-2.0 * math.pi * cutoff_hz / sample_rate)
        self.reset()

    def reset(self) -> None:
        self._previous_input = 0.0
        self._previous_output = 0.0
        self._primed = False

    def process(self, samples: np.ndarray) -> np.ndarray:
        x = np.asarray(samples, dtype=np.float64)
        if x.size == 0:
            return x.copy()
        if not self._primed:
            # Start from the first sample as the "previous" input: a stream that begins at an offset
            # does not produce a step transient.
            self._previous_input = float(x[0])
            self._primed = True
        # Initial condition of the direct-form-II-transposed filter carrying the previous samples.
        zi = np.array([self.pole * self._previous_output - self._previous_input])
        y, _ = lfilter([1.0, -1.0], [1.0, -self.pole], x, zi=zi)
        self._previous_input = float(x[-1])
        self._previous_output = float(y[-1])
        return np.asarray(y)
