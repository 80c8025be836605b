"""Audio messages into the analysis: decoded, checked, anchored on ROS time, and the analysis (re)started
at the message's sample rate.

Each message's stamp is the capture time of its first sample (0: unstamped, the chunk's last sample is
taken to have arrived now). A change of sample rate flushes the open syllable and restarts the analysis
(``seq`` continues, the speaker statistics are kept). Bad messages (unknown format, partial frames, an
unsupported rate) are dropped with the reason, and the analysis goes on.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from prosody_audio.audio_io import AudioFormatError
from prosody_audio.audio_sources import TopicAudioBuffer
from prosody_audio.prosody_pipeline import PipelineOutput, ProsodyPipeline


@dataclass
class TopicPush:
    """What one message gave: outputs to publish, or why it was dropped; and what to warn about."""

    outputs: list[PipelineOutput] = field(default_factory=list)
    dropped: str | None = None
    nonfinite_samples: int = 0
    #: the previous sample rate when this message restarted the analysis at another one
    restarted_from_hz: int | None = None


class TopicAudioInput:
    """One audio topic's messages into one :class:`ProsodyPipeline` (module docstring).

    ``check_rate(rate)`` raises ValueError naming the problem when the analysis cannot run at ``rate``;
    ``new_pipeline(rate)`` builds the analysis for the first message."""

    def __init__(self, check_rate: Callable[[int], None], new_pipeline: Callable[[int], ProsodyPipeline]) -> None:
        self.buffer = TopicAudioBuffer()
        self.check_rate = check_rate
        self.new_pipeline = new_pipeline
        self.pipeline: ProsodyPipeline | None = None

    def push(self, data: bytes | Sequence[int], sample_format: str, channels: int, sample_rate: int,
             stamp_ns: int, coding_format: str, now_ns: int) -> TopicPush:
        try:
            decoded = self.buffer.decode(data, sample_format, channels, sample_rate, stamp_ns, coding_format)
        except AudioFormatError as error:
            return TopicPush(dropped=str(error))
        result = TopicPush(nonfinite_samples=decoded.quality.n_nonfinite)
        rate = decoded.chunk.sample_rate
        if self.pipeline is None or self.pipeline.sample_rate != rate:
            try:
                self.check_rate(rate)
            except ValueError as error:
                return TopicPush(dropped=str(error))
            if self.pipeline is None:
                self.pipeline = self.new_pipeline(rate)
            else:
                result.restarted_from_hz = self.pipeline.sample_rate
                result.outputs.append(self.pipeline.finish())
                self.pipeline.restart(rate)
        first_sample_ns = decoded.stamp_ns or now_ns - round(decoded.chunk.duration_s * 1e9)
        self.pipeline.timeline.add_anchor(self.pipeline.audio_time_s, first_sample_ns)
        result.outputs.append(self.pipeline.push(decoded.chunk.samples))
        return result
