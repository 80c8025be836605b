"""TopicAudioInput: audio messages anchored on ROS time, a rate change restarts the analysis, bad ones dropped."""

from __future__ import annotations

import numpy as np

from prosody_audio.audio_io import encode_pcm
from prosody_audio.config import ProsodyConfig
from prosody_audio.prosody_pipeline import ProsodyPipeline
from prosody_audio.topic_input import TopicAudioInput

NS = 10**9


def _input() -> TopicAudioInput:
    config = ProsodyConfig()
    return TopicAudioInput(config.check_sample_rate, lambda rate: ProsodyPipeline(rate, config))


def _tone(rate: int, seconds: float) -> bytes:
    t = np.arange(round(rate * seconds)) / rate
    return encode_pcm(0.3 * np.sin(2 * np.pi * 150 * t), "S16LE")


def test_stamps_anchor_audio_time_and_unstamped_messages_end_now() -> None:
    topic = _input()
    first = topic.push(_tone(16000, 0.1), "S16LE", 1, 16000, 5 * NS, "raw", now_ns=9 * NS)
    assert first.dropped is None and topic.pipeline is not None
    assert topic.pipeline.timeline.to_ros_ns(0.0) == 5 * NS  # the stamp is the first sample's capture time
    topic.push(_tone(16000, 0.1), "S16LE", 1, 16000, 0, "raw", now_ns=6 * NS)
    assert topic.pipeline.timeline.to_ros_ns(0.1) == 6 * NS - NS // 10  # unstamped: its last sample arrived now


def test_a_rate_change_restarts_the_analysis_and_a_bad_message_is_dropped_naming_why() -> None:
    topic = _input()
    topic.push(_tone(16000, 0.2), "S16LE", 1, 16000, NS, "raw", now_ns=2 * NS)
    pipeline = topic.pipeline
    changed = topic.push(_tone(48000, 0.1), "S16LE", 1, 48000, 2 * NS, "raw", now_ns=3 * NS)
    assert changed.restarted_from_hz == 16000 and topic.pipeline is pipeline and pipeline.sample_rate == 48000
    assert len(changed.outputs) == 2  # the flushed stream's last output, then the new stream's
    bad = topic.push(b"\x00", "S16LE", 1, 48000, 3 * NS, "raw", now_ns=4 * NS)
    assert bad.dropped is not None and not bad.outputs
    assert topic.pipeline.sample_rate == 48000  # the analysis goes on
