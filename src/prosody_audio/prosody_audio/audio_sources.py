"""Where the node's audio comes from: a file, a microphone (sounddevice/PortAudio) or a topic.

Each source hands out :class:`AudioChunk` objects: mono float64 samples in [-1, 1] and the *audio time*
of their first sample, i.e. seconds of audio since the source started (gaps the source knows about are
filled with silence so audio time keeps pace with the wall clock). Mapping audio time to ROS time is the
node's business (:class:`prosody_audio.prosody_pipeline.AudioTimeline`). No ROS imports here.
"""

from __future__ import annotations

import collections
import logging
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from prosody_audio.audio_io import (
    FILE_BLOCK_FRAMES,
    MAX_SAMPLE_RATE,
    MIN_SAMPLE_RATE,
    AudioFile,
    AudioFormatError,
    DcBlocker,
    SampleQuality,
    decode_pcm,
    sanitize_samples,
)

_LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class AudioChunk:
    """Consecutive mono samples and the audio time (seconds since the source began) of the first one."""

    samples: np.ndarray
    sample_rate: int
    start_s: float

    @property
    def duration_s(self) -> float:
        return self.samples.size / self.sample_rate

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s


class FileSource:
    """A file cut into fixed chunks (default 10 ms), optionally repeated without end.

    ``audio`` is either the decoded samples or an open :class:`prosody_audio.audio_io.AudioFile`, which is
    then decoded a block at a time (memory stays bounded for files of any length).  Pacing is the
    caller's: :meth:`next_chunk` as fast as possible, :meth:`chunks_until` for real time (all chunks whose
    last sample lies at or before the given audio time). When looping, audio time keeps increasing across
    repetitions (the stream is not reset) and a chunk never spans the file's end.
    """

    def __init__(self, audio: np.ndarray | AudioFile, sample_rate: int, chunk_s: float = 0.01,
                 loop: bool = False) -> None:
        if sample_rate <= 0:
            raise ValueError(f"sample_rate must be > 0, got {sample_rate}")
        if chunk_s <= 0:
            raise ValueError(f"chunk_s must be > 0, got {chunk_s}")
        if isinstance(audio, AudioFile):
            if audio.sample_rate != sample_rate:
                raise ValueError(f"sample_rate {sample_rate} Hz does not match {audio.path} ({audio.sample_rate} Hz)")
            self._file: AudioFile | None = audio
            self._size = audio.n_samples
            self._block = np.zeros(0)
        else:
            self._file = None
            self._block = np.asarray(audio, dtype=np.float64)
            if self._block.ndim != 1 or self._block.size == 0:
                raise ValueError(f"samples must be a non-empty 1-D array, got shape {self._block.shape}")
            self._size = self._block.size
        self._block_start = 0  # file index of self._block[0]
        self.sample_rate = sample_rate
        self.chunk_samples = max(1, round(chunk_s * sample_rate))
        self.loop = loop
        self._file_index = 0  # next sample within the file
        self._emitted = 0  # samples handed out so far (audio time * rate)

    @property
    def position_s(self) -> float:
        """Audio time of the next sample to be handed out."""
        return self._emitted / self.sample_rate

    @property
    def exhausted(self) -> bool:
        return not self.loop and self._file_index >= self._size

    def _samples(self, start: int, stop: int) -> np.ndarray:
        """File samples [start, stop), decoding the next block of the file when they lie beyond this one."""
        if self._file is not None and not (self._block_start <= start and stop <= self._block_start + self._block.size):
            self._block = self._file.read(start, max(stop - start, FILE_BLOCK_FRAMES))
            self._block_start = start
        return self._block[start - self._block_start : stop - self._block_start]

    def next_chunk(self) -> AudioChunk | None:
        """The next chunk, or None once a non-looping file has been read to its end."""
        if self._file_index >= self._size:
            if not self.loop:
                return None
            self._file_index = 0
        stop = min(self._file_index + self.chunk_samples, self._size)
        chunk = AudioChunk(self._samples(self._file_index, stop), self.sample_rate, self.position_s)
        self._emitted += stop - self._file_index
        self._file_index = stop
        return chunk

    def chunks_until(self, audio_time_s: float) -> list[AudioChunk]:
        """Every remaining chunk that ends at or before ``audio_time_s`` (real-time pacing)."""
        chunks = []
        while not self.exhausted:
            remaining_in_file = self._size - (self._file_index % self._size)
            next_end = self._emitted + min(self.chunk_samples, remaining_in_file)
            if next_end / self.sample_rate > audio_time_s + 1e-9:
                break
            chunk = self.next_chunk()
            if chunk is None:
                break
            chunks.append(chunk)
        return chunks


class MicrophoneError(RuntimeError):
    """The microphone cannot be opened: PortAudio missing, no input device, unknown device, bad rate."""


def load_sounddevice() -> ModuleType:
    """Import sounddevice, turning "PortAudio library not found" into a :class:`MicrophoneError`."""
    try:
        import sounddevice
    except ImportError as error:
        raise MicrophoneError(f"cannot use a microphone: the sounddevice package is missing ({error})") from error
    except OSError as error:  # raised at import time when libportaudio is absent
        raise MicrophoneError(
            f"cannot use a microphone: {error}. Install PortAudio (Debian/Ubuntu: "
            f"`sudo apt install libportaudio2`) or use source:=file / source:=topic"
        ) from error
    return sounddevice


def _input_devices(backend: Any) -> list[tuple[int, str]]:
    return [
        (index, str(info["name"]))
        for index, info in enumerate(backend.query_devices())
        if int(info.get("max_input_channels", 0)) > 0
    ]


def resolve_input_device(backend: Any, device: str | int | None) -> int | None:
    """Device index for ``device``: None/"" = the default input, an int or digit string = an index,
    otherwise an exact or unique case-insensitive substring of a device name.

    Raises:
        MicrophoneError: no input device at all, index out of range / not an input, name not found or
            ambiguous (the message lists the input devices).
    """
    try:
        inputs = _input_devices(backend)
    except Exception as error:  # PortAudio errors surface as sounddevice.PortAudioError
        raise MicrophoneError(f"cannot list audio devices: {error}") from error
    listing = "; ".join(f"{index}: {name}" for index, name in inputs) or "none"
    if not inputs:
        raise MicrophoneError("no audio input device found (PortAudio lists no device with input channels)")
    if device is None or (isinstance(device, str) and device.strip() == ""):
        return None
    if isinstance(device, int) or (isinstance(device, str) and device.strip().lstrip("-").isdigit()):
        index = int(device)
        if index not in {i for i, _ in inputs}:
            raise MicrophoneError(f"device index {index} is not an audio input; input devices: {listing}")
        return index
    wanted = device.strip().lower()
    exact = [index for index, name in inputs if name.lower() == wanted]
    if exact:
        return exact[0]
    partial = [index for index, name in inputs if wanted in name.lower()]
    if len(partial) == 1:
        return partial[0]
    if not partial:
        raise MicrophoneError(f"no input device named like {device!r}; input devices: {listing}")
    raise MicrophoneError(f"device name {device!r} is ambiguous; input devices: {listing}")


class MicrophoneSource:
    """Live input through sounddevice.InputStream, read without blocking with :meth:`read`.

    Overruns: a block flagged ``input_overflow`` by PortAudio means input was lost before it; the gap is
    measured from the blocks' ADC timestamps (``inputBufferAdcTime``) and inserted as *silence* so audio
    time stays aligned with the clock (a syllable is never stretched across the hole, silence ends it).
    When the consumer falls behind and ``max_queued_blocks`` is reached, new blocks are dropped and also
    replaced by silence. Both are counted (:attr:`overflow_count`, :attr:`dropped_blocks`,
    :attr:`gap_samples`) and logged once per event. Host APIs that report no ADC time (0) give no
    measure of an overflow's length: it is counted, nothing is inserted.

    Args:
        device: name (exact or unique substring), index, or None/"" for the default input.
        sample_rate: capture rate in Hz (PortAudio rejects rates the device cannot do).
        block_ms: PortAudio block length.
        channels: captured channels, mixed down to mono by their mean.
        backend: the sounddevice module, or a stand-in with the same API (tests).
    """

    def __init__(
        self,
        device: str | int | None = None,
        sample_rate: int = 16000,
        block_ms: float = 10.0,
        channels: int = 1,
        max_queued_blocks: int = 1000,
        backend: Any = None,
    ) -> None:
        if sample_rate <= 0:
            raise MicrophoneError(f"sample_rate must be > 0, got {sample_rate}")
        if block_ms <= 0:
            raise MicrophoneError(f"block_ms must be > 0, got {block_ms}")
        self._backend = backend if backend is not None else load_sounddevice()
        self.device = resolve_input_device(self._backend, device)
        self.sample_rate = int(sample_rate)
        self.block_samples = max(1, round(block_ms * 1e-3 * sample_rate))
        self.channels = int(channels)
        self._queue: collections.deque[tuple[int, np.ndarray]] = collections.deque()
        self._max_queued = max_queued_blocks
        self._lock = threading.Lock()
        self._next_index = 0  # audio-time sample index of the next captured sample (writer side)
        self._read_index = 0  # audio-time sample index of the next sample handed out (reader side)
        self._last_adc_end: float | None = None
        self.overflow_count = 0
        self.dropped_blocks = 0
        self.gap_samples = 0
        self._reported = (0, 0)  # (overflows, dropped blocks) at the last overrun_report
        self.first_block_adc_time: float | None = None
        self._blocker = DcBlocker(self.sample_rate)
        self._stream: Any = None

    def check(self) -> None:
        """MicrophoneError unless the device can capture at this rate and channel count (opens nothing)."""
        try:
            self._backend.check_input_settings(
                device=self.device, channels=self.channels, samplerate=self.sample_rate, dtype="float32"
            )
        except Exception as error:  # sounddevice.PortAudioError, ValueError for bad settings
            raise MicrophoneError(self._cannot_open(error)) from error

    def start(self) -> None:
        self.check()
        try:
            self._stream = self._backend.InputStream(
                device=self.device,
                channels=self.channels,
                samplerate=self.sample_rate,
                blocksize=self.block_samples,
                dtype="float32",
                callback=self._callback,
            )
            self._stream.start()
        except MicrophoneError:
            raise
        except Exception as error:  # sounddevice.PortAudioError, ValueError for bad settings
            raise MicrophoneError(self._cannot_open(error)) from error

    def _cannot_open(self, error: Exception) -> str:
        return (f"cannot open input device {self.device if self.device is not None else 'default'} at "
                f"{self.sample_rate} Hz x {self.channels} channel(s): {error}")

    def stop(self) -> None:
        if self._stream is not None:
            self._stream.stop()
            self._stream.close()
            self._stream = None

    def _callback(self, indata: np.ndarray, frames: int, time_info: Any, status: Any) -> None:
        """PortAudio thread: stamp the block with its audio-time index; never block, never raise."""
        adc_time = float(getattr(time_info, "inputBufferAdcTime", 0.0) or 0.0)
        with self._lock:
            if self.first_block_adc_time is None:
                self.first_block_adc_time = adc_time
            if getattr(status, "input_overflow", False):
                self.overflow_count += 1
                if adc_time > 0.0 and self._last_adc_end is not None:
                    lost = round((adc_time - self._last_adc_end) * self.sample_rate)
                    if lost > 0:
                        self._next_index += lost
                        self.gap_samples += lost
            block = np.asarray(indata, dtype=np.float64)
            block = block.mean(axis=1) if block.ndim == 2 else block
            if len(self._queue) >= self._max_queued:
                self.dropped_blocks += 1
                self.gap_samples += frames
            else:
                self._queue.append((self._next_index, block.copy()))
            self._next_index += frames
            if adc_time > 0.0:
                self._last_adc_end = adc_time + frames / self.sample_rate

    def overrun_report(self) -> str | None:
        """A line on the overruns since the last report (None when there were none)."""
        counts = (self.overflow_count, self.dropped_blocks)
        if counts == self._reported:
            return None
        self._reported = counts
        return (f"microphone overruns: {counts[0]} PortAudio overflows, {counts[1]} blocks dropped, "
                f"{1e3 * self.gap_samples / self.sample_rate:.0f} ms filled with silence")

    def read(self) -> list[AudioChunk]:
        """All blocks captured since the last call, DC-blocked, with silence where input was lost."""
        with self._lock:
            items = list(self._queue)
            self._queue.clear()
        chunks = []
        for start_index, block in items:
            if start_index > self._read_index:
                gap = start_index - self._read_index
                _LOG.warning("microphone lost %.1f ms of input; inserted as silence", 1e3 * gap / self.sample_rate)
                silence = self._blocker.process(np.zeros(gap))
                chunks.append(AudioChunk(silence, self.sample_rate, self._read_index / self.sample_rate))
                self._read_index = start_index
            clean = np.clip(self._blocker.process(block), -1.0, 1.0)
            chunks.append(AudioChunk(clean, self.sample_rate, self._read_index / self.sample_rate))
            self._read_index += block.size
        return chunks


@dataclass(frozen=True)
class TopicChunk:
    """A decoded topic message: the chunk in the buffer's audio time, its header stamp, what was fixed."""

    chunk: AudioChunk
    stamp_ns: int
    quality: SampleQuality
    stream_restarted: bool  # True when the format or rate changed and the analysis must restart


class TopicAudioBuffer:
    """Decodes audio messages (raw PCM + format) into a continuous stream, one message at a time.

    - Decoding errors raise :class:`prosody_audio.audio_io.AudioFormatError` (the node logs and drops).
    - NaN/inf in float PCM become 0; a DC offset is removed by a causal :class:`DcBlocker`.
    - A change of sample rate (or of format/channels) restarts audio time at 0 and sets
      ``stream_restarted``: the analysis must be reset, its frames and pitch tracks no longer apply.
    - ``coding_format`` other than "raw" / "" is rejected.
    """

    def __init__(self, dc_cutoff_hz: float = 10.0) -> None:
        self.dc_cutoff_hz = dc_cutoff_hz
        self.sample_rate: int | None = None
        self._format: tuple[str, int] | None = None
        self._blocker: DcBlocker | None = None
        self._samples_seen = 0

    def decode(
        self, data: bytes | Sequence[int], sample_format: str, channels: int, sample_rate: int,
        stamp_ns: int, coding_format: str = "raw",
    ) -> TopicChunk:
        if coding_format not in ("", "raw"):
            raise AudioFormatError(f"coding_format {coding_format!r} is not decoded; only 'raw' PCM is")
        if not MIN_SAMPLE_RATE <= sample_rate <= MAX_SAMPLE_RATE:
            raise AudioFormatError(
                f"sample_rate {sample_rate} Hz is outside the supported {MIN_SAMPLE_RATE}..{MAX_SAMPLE_RATE} Hz"
            )
        raw = decode_pcm(bytes(data), sample_format, channels)
        if raw.size == 0:
            raise AudioFormatError("message carries no samples")
        restarted = False
        if self.sample_rate != sample_rate or self._format != (sample_format, channels):
            restarted = self.sample_rate is not None
            self.sample_rate = sample_rate
            self._format = (sample_format, channels)
            self._blocker = DcBlocker(sample_rate, self.dc_cutoff_hz)
            self._samples_seen = 0
        assert self._blocker is not None
        clean, quality = sanitize_samples(raw)
        # the high-pass of a full-scale step overshoots: keep the analysis' [-1, 1] contract
        filtered = np.clip(self._blocker.process(clean), -1.0, 1.0)
        chunk = AudioChunk(filtered, sample_rate, self._samples_seen / sample_rate)
        self._samples_seen += filtered.size
        return TopicChunk(chunk, stamp_ns, quality, restarted)
