"""The node's ROS-free chain: time mapping, voice activity, stamped and numbered syllables."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from prosody_audio.audio_io import load_audio
from prosody_audio.audio_sources import FileSource
from prosody_audio.prosody_pipeline import AudioTimeline, PipelineOutput, ProsodyPipeline, VoiceActivityTracker

NS = 1_000_000_000


def test_timeline_maps_through_the_latest_anchor() -> None:
    timeline = AudioTimeline()
    timeline.add_anchor(0.0, 100 * NS)
    timeline.add_anchor(1.0, 102 * NS)  # a 1 s gap between messages
    assert timeline.to_ros_ns(0.5) == 100 * NS + NS // 2
    assert timeline.to_ros_ns(1.25) == 102 * NS + NS // 4
    assert timeline.to_ros_ns(-0.1) == 100 * NS - NS // 10  # before the first anchor: first anchor
    with pytest.raises(ValueError, match="audio-time order"):
        timeline.add_anchor(0.5, 0)


def test_timeline_without_anchor_is_an_error() -> None:
    with pytest.raises(RuntimeError, match="no anchor"):
        AudioTimeline().to_ros_ns(0.0)


def test_timeline_keeps_bounded_memory() -> None:
    timeline = AudioTimeline(max_anchors=10)
    for k in range(100):
        timeline.add_anchor(float(k), k * NS)
    assert len(timeline) <= 10
    assert timeline.to_ros_ns(99.5) == 99 * NS + NS // 2


def test_voice_activity_has_a_hangover() -> None:
    tracker = VoiceActivityTracker(hangover_s=0.05)
    times = np.arange(20) * 0.01
    voiced = np.zeros(20, dtype=bool)
    voiced[3:6] = True
    voiced[8] = True  # 20 ms pause: bridged
    changes = tracker.update(times, voiced)
    assert changes == [(pytest.approx(0.03), True), (pytest.approx(0.14), False)]


def _run(pipeline: ProsodyPipeline, samples: np.ndarray, sample_rate: int) -> list[PipelineOutput]:
    source = FileSource(samples, sample_rate, chunk_s=0.01)
    outputs = []
    while (chunk := source.next_chunk()) is not None:
        outputs.append(pipeline.push(chunk.samples))
    outputs.append(pipeline.finish())
    return outputs


def test_syllables_of_real_speech_are_numbered_and_stamped(speech_dir: Path) -> None:
    samples, rate = load_audio(speech_dir / "arctic_a0009.wav")
    pipeline = ProsodyPipeline(rate, calibration_syllables=4)
    pipeline.timeline.add_anchor(0.0, 1000 * NS)
    outputs = _run(pipeline, samples, rate)
    stamped = [s for out in outputs for s in out.syllables]
    assert [s.seq for s in stamped] == list(range(len(stamped)))
    for s in stamped:
        assert s.start_ns == 1000 * NS + round(s.syllable.start_s * NS)
        assert s.start_ns <= s.peak_ns <= s.end_ns
    assert all(a.end_ns <= b.start_ns for a, b in itertools.pairwise(stamped))
    calibrated = [s for s in stamped if s.normalized.calibrated]
    assert calibrated and all(np.isfinite(s.normalized.intensity) for s in calibrated)
    frames = np.concatenate([out.frames.stamps_ns for out in outputs])
    assert frames.size == pytest.approx(samples.size / rate * 100, abs=2)
    assert np.all(np.diff(frames) == NS // 100)
    activity = [change for out in outputs for change in out.voice_activity]
    assert activity and activity[0][1] is True


def test_restart_keeps_seq_and_speaker(speech_dir: Path) -> None:
    samples, rate = load_audio(speech_dir / "arctic_a0009.wav")
    pipeline = ProsodyPipeline(rate, calibration_syllables=4)
    pipeline.timeline.add_anchor(0.0, 0)
    first = sum(len(out.syllables) for out in _run(pipeline, samples, rate))
    pipeline.restart(8000)
    pipeline.timeline.add_anchor(0.0, 10 * NS)
    second = [s for out in _run(pipeline, samples[::2], 8000) for s in out.syllables]
    assert second and second[0].seq == first
    assert second[0].normalized.calibrated  # speaker statistics carried over
    assert second[0].start_ns >= 10 * NS


def test_reset_speaker_restarts_calibration(speech_dir: Path) -> None:
    samples, rate = load_audio(speech_dir / "arctic_a0009.wav")
    pipeline = ProsodyPipeline(rate, calibration_syllables=3)
    pipeline.timeline.add_anchor(0.0, 0)
    source = FileSource(samples, rate)
    calibrated_seen = False
    while (chunk := source.next_chunk()) is not None and not calibrated_seen:
        calibrated_seen = any(s.normalized.calibrated for s in pipeline.push(chunk.samples).syllables)
    assert calibrated_seen
    pipeline.reset_speaker()
    rest = []
    while (chunk := source.next_chunk()) is not None:
        rest.extend(pipeline.push(chunk.samples).syllables)
    assert rest and not rest[0].normalized.calibrated


def test_silence_and_noise_give_no_crash_and_few_syllables() -> None:
    rate = 16000
    rng = np.random.default_rng(3)
    for signal in (np.zeros(rate), rng.normal(0.0, 0.1, rate)):
        pipeline = ProsodyPipeline(rate)
        pipeline.timeline.add_anchor(0.0, 0)
        outputs = _run(pipeline, signal, rate)
        assert sum(len(out.syllables) for out in outputs) <= 2
