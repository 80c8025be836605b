"""Audio input for the prosody analysis: files (WAV/FLAC) and raw PCM bytes from a topic.

Everything the analysis receives is mono float64 in [-1, 1] at the source's own sample rate; the
analysis (report chapter 4: pitch by autocorrelation, intensity from the squared signal) works at any
rate, so nothing is resampled here.

Documented handling of bad input:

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

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import numpy as np
import soundfile as sf

MIN_SAMPLE_RATE = 8000
MAX_SAMPLE_RATE = 48000
# |x| at or above this fraction of full scale counts as clipped (an unsigned 8-bit full-scale sample
# is 127/128 = 0.992, so the level must sit below that).
CLIP_LEVEL = 0.99
# Files are decoded in blocks of this many frames (about 1.5 s at 44.1 kHz): memory stays bounded whatever
# the file's length.
FILE_BLOCK_FRAMES = 1 << 16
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


class AudioFile:
    """A WAV/FLAC file (any libsndfile format) read as mono float64 in blocks, in bounded memory.

    Opening validates the file and scans it once (block by block) for its true length (libsndfile's
    header count is not trusted: a file truncated inside its data chunk has fewer samples), its DC offset,
    NaN/inf and clipped samples and its peak; :meth:`read` and :meth:`blocks` then decode any part of it
    with the same handling as :func:`read_audio` (NaN/inf -> 0, the file's mean removed when
    ``remove_dc``, clipped to [-1, 1]).  Close it (or use it as a context manager) when done.

    Raises:
        AudioFormatError: the file is missing, not audio, corrupt, empty, or its rate is out of range.
    """

    def __init__(self, path: str | Path, remove_dc: bool = True) -> None:
        self.path = Path(path)
        path = self.path
        if not path.exists():
            raise AudioFormatError(f"{path}: no such file")
        if not path.is_file():
            raise AudioFormatError(f"{path}: not a regular file")
        if path.stat().st_size == 0:
            raise AudioFormatError(f"{path}: empty file (0 bytes), not audio")
        try:
            self._file = sf.SoundFile(str(path))
        except sf.LibsndfileError as error:
            raise AudioFormatError(f"{path}: not a readable audio file ({error.error_string})") from error
        except (RuntimeError, TypeError) as error:  # soundfile raises these for some malformed headers
            raise AudioFormatError(f"{path}: not a readable audio file ({error})") from error
        try:
            self.sample_rate = int(self._file.samplerate)
            self.source_channels = int(self._file.channels)
            self.subtype = str(self._file.subtype)
            if not MIN_SAMPLE_RATE <= self.sample_rate <= MAX_SAMPLE_RATE:
                raise AudioFormatError(
                    f"{path}: sample rate {self.sample_rate} Hz is outside the supported "
                    f"{MIN_SAMPLE_RATE}..{MAX_SAMPLE_RATE} Hz; resample it first "
                    f"(e.g. sox in.wav -r 16000 out.wav)"
                )
            self._scan(remove_dc)
        except BaseException:
            self._file.close()
            raise
        self._position = -1  # next frame libsndfile will decode (unknown after the scan: seek first)

    def _scan(self, remove_dc: bool) -> None:
        n = n_nonfinite = n_clipped = 0
        total = 0.0
        low, high = math.inf, -math.inf
        try:
            for block in self._file.blocks(FILE_BLOCK_FRAMES, dtype="float64", always_2d=True):
                mono = self._mono(block)
                finite = np.isfinite(mono)
                if not finite.all():
                    n_nonfinite += int(mono.size - np.count_nonzero(finite))
                    mono = np.where(finite, mono, 0.0)
                n_clipped += int(np.count_nonzero(np.abs(mono) >= CLIP_LEVEL))
                n += mono.size
                total += float(mono.sum())
                low, high = min(low, float(mono.min())), max(high, float(mono.max()))
        except sf.LibsndfileError as error:
            raise AudioFormatError(f"{self.path}: not a readable audio file ({error.error_string})") from error
        except (RuntimeError, TypeError) as error:
            raise AudioFormatError(f"{self.path}: not a readable audio file ({error})") from error
        if n == 0:
            raise AudioFormatError(f"{self.path}: contains no audio samples (header only or truncated header)")
        self.n_samples = n
        self.dc_offset = total / n if remove_dc else 0.0
        self.quality = SampleQuality(n, n_nonfinite, n_clipped, self.dc_offset)
        # largest |sample| after the DC removal and the clipping of read()
        self.peak = max(abs(min(max(high - self.dc_offset, -1.0), 1.0)), abs(min(max(low - self.dc_offset, -1.0), 1.0)))

    def _mono(self, block: np.ndarray) -> np.ndarray:
        return block.mean(axis=1) if self.source_channels > 1 else block[:, 0]

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.sample_rate

    def read(self, start: int, count: int) -> np.ndarray:
        """Samples [start, start + count) (fewer at the end of the file), mono float64, cleaned."""
        start = max(0, int(start))
        count = max(0, min(int(count), self.n_samples - start))
        if start != self._position:
            self._file.seek(start)
        raw = self._file.read(count, dtype="float64", always_2d=True)
        self._position = start + raw.shape[0]
        mono = self._mono(raw)
        clean = np.where(np.isfinite(mono), mono, 0.0)
        if self.dc_offset:
            clean -= self.dc_offset
        return np.clip(clean, -1.0, 1.0, out=clean)

    def blocks(self, block_samples: int = FILE_BLOCK_FRAMES) -> Iterator[np.ndarray]:
        """The whole file, front to back, in blocks of ``block_samples`` (the last one shorter)."""
        for start in range(0, self.n_samples, max(1, int(block_samples))):
            yield self.read(start, block_samples)

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> AudioFile:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()


def read_audio(path: str | Path, remove_dc: bool = True) -> LoadedAudio:
    """Decode a whole WAV/FLAC (any libsndfile format) file to mono float64, see the module docstring
    (:class:`AudioFile` reads long files in blocks instead).

    Raises:
        AudioFormatError: the file is missing, not audio, corrupt, empty, or its rate is out of range.
    """
    with AudioFile(path, remove_dc=remove_dc) as audio:
        samples = audio.read(0, audio.n_samples)
        return LoadedAudio(samples, audio.sample_rate, audio.source_channels, audio.subtype, audio.quality)


def load_audio(path: str | Path, remove_dc: bool = True) -> tuple[np.ndarray, int]:
    """Load ``path`` as mono float64 in [-1, 1] and its sample rate; log a warning for each fix made.

    See :func:`read_audio` for the details and :class:`SampleQuality` for what is reported.
    """
    loaded = read_audio(path, remove_dc=remove_dc)
    problems = loaded.quality.problems()
    if problems:
        import logging  # only here: logging's import is a tenth of prosody-extract's start-up

        for problem in problems:
            logging.getLogger(__name__).warning("%s: %s", path, problem)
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
        from scipy.signal import lfilter  # live sources only: importing scipy.signal costs ~1 s of start-up

        self._lfilter = lfilter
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
        y, _ = self._lfilter([1.0, -1.0], [1.0, -self.pole], x, zi=zi)
        self._previous_input = float(x[-1])
        self._previous_output = float(y[-1])
        return np.asarray(y)
