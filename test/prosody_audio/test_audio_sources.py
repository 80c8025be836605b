"""File pacing, microphone error paths and overrun handling, topic decoding."""

from __future__ import annotations

import builtins
import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import soundfile as sf
from hypothesis import given, settings
from hypothesis import strategies as st

from prosody_audio.audio_io import PCM_FORMATS, AudioFormatError, encode_pcm, load_audio
from prosody_audio.audio_sources import (
    FileSource,
    MicrophoneError,
    MicrophoneSource,
    TopicAudioBuffer,
    load_sounddevice,
    resolve_input_device,
)
from prosody_audio.stream import ProsodyStream


def test_file_source_chunks_cover_the_file_once() -> None:
    samples = np.arange(1005, dtype=np.float64)
    source = FileSource(samples, 1000, chunk_s=0.01)
    chunks = []
    while (chunk := source.next_chunk()) is not None:
        chunks.append(chunk)
    assert [c.samples.size for c in chunks] == [10] * 100 + [5]
    np.testing.assert_array_equal(np.concatenate([c.samples for c in chunks]), samples)
    assert [c.start_s for c in chunks[:3]] == pytest.approx([0.0, 0.01, 0.02])
    assert source.exhausted and source.next_chunk() is None


def test_file_source_loop_keeps_audio_time_increasing() -> None:
    source = FileSource(np.ones(25), 1000, chunk_s=0.01, loop=True)
    chunks = [source.next_chunk() for _ in range(7)]
    assert [c.samples.size for c in chunks if c] == [10, 10, 5, 10, 10, 5, 10]
    starts = [c.start_s for c in chunks if c]
    assert starts == pytest.approx([0.0, 0.01, 0.02, 0.025, 0.035, 0.045, 0.05])
    assert not source.exhausted


def test_file_source_real_time_pacing_hands_out_only_due_chunks() -> None:
    source = FileSource(np.zeros(1000), 1000, chunk_s=0.01)
    assert source.chunks_until(0.005) == []
    assert len(source.chunks_until(0.035)) == 3
    assert source.position_s == pytest.approx(0.03)
    assert len(source.chunks_until(10.0)) == 97
    assert source.exhausted


def test_missing_portaudio_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    real_import = builtins.__import__

    def import_without_portaudio(name: str, *args: Any, **kwargs: Any) -> Any:
        if name == "sounddevice":
            raise OSError("PortAudio library not found")
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(sys.modules, "sounddevice", raising=False)
    monkeypatch.setattr(builtins, "__import__", import_without_portaudio)
    with pytest.raises(MicrophoneError, match=r"PortAudio library not found\. Install PortAudio"):
        load_sounddevice()
    with pytest.raises(MicrophoneError, match="libportaudio2"):
        MicrophoneSource(device=None)


@pytest.mark.skipif(importlib.util.find_spec("sounddevice") is None, reason="sounddevice not installed")
def test_this_machine_without_a_microphone_gets_a_clear_error() -> None:
    """On the real backend: either PortAudio is missing or it lists no input; both are clean errors."""
    try:
        backend = load_sounddevice()
    except MicrophoneError as error:
        assert "PortAudio" in str(error)
        return
    if any(int(d["max_input_channels"]) > 0 for d in backend.query_devices()):
        pytest.skip("this machine has an audio input device")
    with pytest.raises(MicrophoneError, match="no audio input device found"):
        MicrophoneSource(device=None)


class FakeStream:
    def __init__(self, callback: Any, **settings: Any) -> None:
        self.callback = callback
        self.settings = settings
        self.started = False

    def start(self) -> None:
        self.started = True

    def stop(self) -> None:
        self.started = False

    def close(self) -> None:
        pass


class FakeSounddevice:
    """The part of the sounddevice API that MicrophoneSource uses."""

    def __init__(self, devices: list[dict[str, Any]], reject_rate: bool = False) -> None:
        self.devices = devices
        self.reject_rate = reject_rate
        self.stream: FakeStream | None = None

    def query_devices(self) -> list[dict[str, Any]]:
        return self.devices

    def check_input_settings(self, **settings: Any) -> None:
        if self.reject_rate:
            raise ValueError("Invalid sample rate [PaErrorCode -9997]")

    def InputStream(self, callback: Any, **settings: Any) -> FakeStream:
        self.stream = FakeStream(callback, **settings)
        return self.stream


DEVICES = [
    {"name": "HDA Intel PCH: ALC3246 Analog", "max_input_channels": 2},
    {"name": "HDMI 0", "max_input_channels": 0},
    {"name": "USB Audio Device: Mic", "max_input_channels": 1},
]


def test_no_input_device_is_a_clear_error() -> None:
    with pytest.raises(MicrophoneError, match="no audio input device found"):
        MicrophoneSource(backend=FakeSounddevice([{"name": "HDMI 0", "max_input_channels": 0}]))


def test_device_by_name_or_index() -> None:
    backend = FakeSounddevice(DEVICES)
    assert resolve_input_device(backend, "usb") == 2
    assert resolve_input_device(backend, "HDA Intel PCH: ALC3246 Analog") == 0
    assert resolve_input_device(backend, "2") == 2
    assert resolve_input_device(backend, 0) == 0
    assert resolve_input_device(backend, "") is None
    with pytest.raises(MicrophoneError, match=r"device index 1 is not an audio input; input devices: 0: HDA"):
        resolve_input_device(backend, 1)
    with pytest.raises(MicrophoneError, match=r"no input device named like 'webcam'"):
        resolve_input_device(backend, "webcam")
    with pytest.raises(MicrophoneError, match=r"'a' is ambiguous"):
        resolve_input_device(backend, "a")


def test_unsupported_rate_is_a_clear_error() -> None:
    source = MicrophoneSource(device="usb", sample_rate=12345, backend=FakeSounddevice(DEVICES, reject_rate=True))
    with pytest.raises(MicrophoneError, match=r"cannot open input device 2 at 12345 Hz x 1 channel\(s\)"):
        source.start()


def _block(value: float, frames: int) -> np.ndarray:
    return np.full((frames, 1), value, dtype=np.float32)


def test_overrun_gap_is_inserted_as_silence_and_counted() -> None:
    backend = FakeSounddevice(DEVICES)
    source = MicrophoneSource(device="usb", sample_rate=1000, block_ms=10, backend=backend)
    source.start()
    assert backend.stream is not None and backend.stream.started
    callback = backend.stream.callback
    ok = SimpleNamespace(input_overflow=False)
    callback(_block(0.5, 10), 10, SimpleNamespace(inputBufferAdcTime=100.00), ok)
    callback(_block(0.5, 10), 10, SimpleNamespace(inputBufferAdcTime=100.01), ok)
    # 30 ms of input lost before this block
    callback(_block(0.5, 10), 10, SimpleNamespace(inputBufferAdcTime=100.05), SimpleNamespace(input_overflow=True))
    chunks = source.read()
    assert source.overflow_count == 1 and source.gap_samples == 30
    assert [c.samples.size for c in chunks] == [10, 10, 30, 10]
    assert [c.start_s for c in chunks] == pytest.approx([0.0, 0.01, 0.02, 0.05])
    assert source.read() == []


def test_consumer_falling_behind_drops_blocks_as_silence() -> None:
    backend = FakeSounddevice(DEVICES)
    source = MicrophoneSource(device=0, sample_rate=1000, block_ms=10, max_queued_blocks=2, backend=backend)
    source.start()
    assert backend.stream is not None
    for k in range(4):
        backend.stream.callback(
            _block(0.1, 10), 10, SimpleNamespace(inputBufferAdcTime=1.0 + 0.01 * k),
            SimpleNamespace(input_overflow=False),
        )
    assert source.dropped_blocks == 2
    first = source.read()
    backend.stream.callback(
        _block(0.1, 10), 10, SimpleNamespace(inputBufferAdcTime=1.04), SimpleNamespace(input_overflow=False)
    )
    second = source.read()
    assert [c.samples.size for c in first] == [10, 10]
    assert [c.samples.size for c in second] == [20, 10]  # the 2 dropped blocks come back as silence
    assert source.gap_samples == 20
    assert second[-1].start_s == pytest.approx(0.04)


def test_microphone_stereo_is_mixed_and_dc_blocked() -> None:
    backend = FakeSounddevice(DEVICES)
    source = MicrophoneSource(device=0, sample_rate=8000, block_ms=10, channels=2, backend=backend)
    source.start()
    assert backend.stream is not None
    block = np.full((80, 2), 0.3, dtype=np.float32)
    for k in range(100):
        backend.stream.callback(
            block, 80, SimpleNamespace(inputBufferAdcTime=0.01 * (k + 1)), SimpleNamespace(input_overflow=False)
        )
    samples = np.concatenate([c.samples for c in source.read()])
    assert samples.size == 8000
    assert np.max(np.abs(samples[800:])) < 1e-3  # a constant input is pure DC


def test_topic_buffer_decodes_and_keeps_audio_time() -> None:
    buffer = TopicAudioBuffer()
    signal = 0.5 * np.sin(np.arange(320) / 16000 * 2 * np.pi * 200)
    first = buffer.decode(encode_pcm(signal[:160], "S16LE"), "S16LE", 1, 16000, stamp_ns=5)
    second = buffer.decode(encode_pcm(signal[160:], "S16LE"), "S16LE", 1, 16000, stamp_ns=10_000_005)
    assert first.chunk.start_s == 0.0 and second.chunk.start_s == pytest.approx(0.01)
    assert not first.stream_restarted and not second.stream_restarted
    assert second.stamp_ns == 10_000_005


def test_topic_buffer_restarts_on_rate_change() -> None:
    buffer = TopicAudioBuffer()
    buffer.decode(encode_pcm(np.zeros(160), "S16LE"), "S16LE", 1, 16000, stamp_ns=0)
    changed = buffer.decode(encode_pcm(np.zeros(80), "S16LE"), "S16LE", 1, 8000, stamp_ns=0)
    assert changed.stream_restarted and changed.chunk.start_s == 0.0 and buffer.sample_rate == 8000


def test_topic_buffer_replaces_nan_and_counts() -> None:
    values = np.zeros(100)
    values[3] = np.nan
    decoded = TopicAudioBuffer().decode(values.astype("<f4").tobytes(), "F32LE", 1, 16000, stamp_ns=0)
    assert decoded.quality.n_nonfinite == 1 and np.all(np.isfinite(decoded.chunk.samples))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"sample_format": "MP3"}, "unknown sample_format 'MP3'"),
        ({"data": b"\x00" * 3}, "3 bytes of S16LE"),
        ({"sample_rate": 0}, "sample_rate 0 Hz is outside"),
        ({"coding_format": "opus"}, "coding_format 'opus' is not decoded"),
        ({"data": b""}, "message carries no samples"),
    ],
)
def test_topic_buffer_rejects_bad_messages(kwargs: dict[str, Any], message: str) -> None:
    arguments: dict[str, Any] = {
        "data": b"\x00" * 320, "sample_format": "S16LE", "channels": 1, "sample_rate": 16000, "stamp_ns": 0,
    }
    arguments.update(kwargs)
    buffer = TopicAudioBuffer()
    with pytest.raises(AudioFormatError, match=message):
        buffer.decode(**arguments)
    # the buffer still works afterwards
    assert buffer.decode(b"\x00" * 320, "S16LE", 1, 16000, stamp_ns=0).chunk.samples.size == 160


@settings(max_examples=300, deadline=None)
@given(
    data=st.binary(max_size=256),
    sample_format=st.sampled_from([*PCM_FORMATS, "S16BE", "", "f32le"]),
    channels=st.integers(0, 8),
    sample_rate=st.sampled_from([0, 7999, 8000, 16000, 44100, 48000, 48001, 2**32 - 1]),
)
def test_topic_buffer_never_fails_other_than_by_a_format_error(
    data: bytes, sample_format: str, channels: int, sample_rate: int
) -> None:
    """Arbitrary message contents: either a clear AudioFormatError or finite samples in [-1, 1]."""
    try:
        decoded = TopicAudioBuffer().decode(data, sample_format, channels, sample_rate, stamp_ns=0)
    except AudioFormatError:
        return
    samples = decoded.chunk.samples
    assert samples.size > 0 and np.all(np.isfinite(samples)) and np.max(np.abs(samples)) <= 1.0


def test_dc_offset_on_a_topic_leaves_the_syllables_unchanged(speech_dir: Path) -> None:
    samples, rate = load_audio(speech_dir / "arctic_a0009.wav")

    def syllable_ends(offset: float) -> list[float]:
        buffer, stream = TopicAudioBuffer(), ProsodyStream(rate)
        ends = []
        for first in range(0, samples.size, 160):
            pcm = encode_pcm(0.5 * samples[first : first + 160] + offset, "S16LE")
            ends += [s.end_s for s in stream.push(buffer.decode(pcm, "S16LE", 1, rate, 0).chunk.samples)[0]]
        return ends + [s.end_s for s in stream.finish()[0]]

    clean, shifted = syllable_ends(0.0), syllable_ends(0.4)
    assert len(shifted) == len(clean)
    np.testing.assert_allclose(shifted, clean, atol=0.021)


def test_a_file_source_reading_blocks_gives_the_same_chunks_as_the_decoded_file(tmp_path: Path) -> None:
    from prosody_audio.audio_io import FILE_BLOCK_FRAMES, AudioFile

    rng = np.random.default_rng(4)
    samples = 0.2 * rng.standard_normal(FILE_BLOCK_FRAMES + 12_345)
    path = tmp_path / "noise.wav"
    sf.write(path, samples, 16000, subtype="FLOAT")
    decoded, rate = load_audio(path)
    with AudioFile(path) as audio:
        from_file = FileSource(audio, rate, chunk_s=0.01, loop=True)
        in_memory = FileSource(decoded, rate, chunk_s=0.01, loop=True)
        for _ in range(2 * decoded.size // 160 + 3):  # twice round the loop
            a, b = from_file.next_chunk(), in_memory.next_chunk()
            assert a is not None and b is not None and a.start_s == b.start_s
            np.testing.assert_array_equal(a.samples, b.samples)
